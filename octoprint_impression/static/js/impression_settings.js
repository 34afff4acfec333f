/*
 * Impression settings tab: the palette editor and the calibration fields.
 *
 * OctoPrint maps settings.plugins.impression into knockout observables with
 * ko.mapping; an editor for arrays of mixes with ratio arrays is awkward on
 * top of that. So the tab edits a plain working copy, loaded when the dialog
 * is shown and written back into the mapped observables in
 * onSettingsBeforeSave, converting every number field to a number (the
 * server validates types). A save the server refuses (HTTP 400 naming the
 * field) is reported as a notification; the dialog and the edits stay.
 */
$(function () {
    var UI = window.ImpressionUI;

    // The fields and the palette's model: impression_settings_fields.js and
    // impression_settings_palette.js.
    var S = UI.settings;
    var getPath = S.getPath,
        setPath = S.setPath,
        toTyped = S.toTyped,
        writeBack = S.writeBack;
    var Field = S.Field,
        Inlet = S.Inlet,
        Ratio = S.Ratio,
        Mix = S.Mix;

    function ImpressionSettingsViewModel(parameters) {
        var self = this;

        self.settingsViewModel = parameters[0];
        self.loginState = parameters[1];
        self.access = parameters[2];

        self.loaded = ko.observable(false);
        self.defaults = ko.observable({});
        self.dialects = ko.observableArray([]);
        self.paletteModes = [
            {
                id: "nearest",
                name: gettext("Nearest mixes (each cluster gets its closest mix)")
            },
            {
                id: "distinct",
                name: gettext("Distinct mixes (no two clusters share a mix)")
            },
            {id: "auto", name: gettext("Automatic (search the whole mixing gamut)")}
        ];
        self.strategies = [
            {id: "contour", name: gettext("Contours (concentric rings per region)")},
            {id: "walk", name: gettext("Walk (point by point with look-ahead)")}
        ];

        self.inlets = ko.observableArray([]);
        self.mixes = ko.observableArray([]);
        self.colorsError = ko.observable(undefined);
        self.apiError = ko.observable(undefined);
        self.saveError = ko.observable(undefined); // a refused save, with the field's label

        var specs = S.fieldSpecs();
        self.groups = {};
        self.fields = [];
        _.each(specs, function (list, group) {
            self.groups[group] = _.map(list, function (spec) {
                var field = new Field(spec, self);
                self.fields.push(field);
                return field;
            });
        });
        self.field = function (key) {
            return _.find(self.fields, function (f) {
                return f.key === key;
            });
        };

        // the painting is sized by its width or its height, never both (the server refuses both)
        var exclusive = function (a, b) {
            self.field(a).value.subscribe(function (value) {
                if (value !== "" && value !== null && value !== undefined)
                    self.field(b).value("");
            });
        };
        exclusive("placement.width_mm", "placement.height_mm");
        exclusive("placement.height_mm", "placement.width_mm");

        self.dialectHint = ko.pureComputed(function () {
            var id = self.field("machine.dialect").value();
            var dialect = _.find(self.dialects(), function (d) {
                return d.id === id;
            });
            return dialect ? dialect.hint : "";
        });

        self.pluginSettings = function () {
            var s = self.settingsViewModel.settings;
            return s && s.plugins && s.plugins.impression;
        };

        // ------------------------------------------------------------ loading

        self.fromTree = function (tree) {
            _.each(self.fields, function (field) {
                var v = getPath(tree, field.key);
                field.value(
                    v === null || v === undefined
                        ? field.type() === "bool"
                            ? false
                            : ""
                        : v
                );
                field.invalid(false);
            });
            var palette = tree.palette || {};
            // a gamut card's stored squares: not edited here, kept and sent along so
            // the swatches show the calibrated colours (calibration section)
            self.measurements = palette.measurements || [];
            self.inlets(
                _.map(palette.inlets || [], function (i) {
                    return new Inlet(i);
                })
            );
            self.mixes(
                _.map(palette.mixes || [], function (m) {
                    return new Mix(self, m);
                })
            );
            self.loaded(true);
            self.requestColors();
        };

        /**
         * Load ``stored`` (the settings as stored now) and keep what was edited here and
         * not saved: a setting (or the palette) keeps its edit unless the store changed
         * it from ``before`` (the settings as stored when the store began).
         */
        self.reloadStored = function (before, stored) {
            var kept = _.filter(self.fields, function (field) {
                return _.isEqual(getPath(before, field.key), getPath(stored, field.key));
            });
            var values = _.map(kept, function (field) {
                return field.value();
            });
            var palette = _.isEqual(before.palette, stored.palette)
                ? {inlets: self.inlets(), mixes: self.mixes(), measurements: self.measurements}
                : undefined;
            self.fromTree(stored);
            _.each(kept, function (field, i) {
                field.value(values[i]);
            });
            if (palette) {
                self.measurements = palette.measurements;
                self.inlets(palette.inlets);
                self.mixes(palette.mixes);
            }
        };

        self.toTree = function () {
            var tree = {};
            _.each(self.fields, function (field) {
                if (!field.type()) return; // not a setting the server knows
                setPath(tree, field.key, toTyped(field.type(), field.value()));
            });
            tree.palette = self.paletteData();
            return tree;
        };

        self.paletteData = function () {
            return {
                inlets: _.map(self.inlets(), function (i) {
                    return {name: i.name(), color: i.color()};
                }),
                mixes: _.map(self.mixes(), function (m) {
                    return m.toData();
                }),
                measurements: self.measurements || []
            };
        };

        self.requestMeta = function () {
            if (!OctoPrint.plugins.impression) return $.Deferred().reject().promise();
            return OctoPrint.plugins.impression
                .get()
                .done(function (data) {
                    self.apiError(undefined);
                    self.defaults(data.defaults || {});
                    self.dialects(data.dialects || []);
                    var schema = data.schema || {};
                    _.each(self.fields, function (field) {
                        field.applySchema(schema[field.key]);
                    });
                })
                .fail(function (xhr) {
                    self.apiError(UI.errorText(xhr));
                });
        };

        // ------------------------------------------------------------ live colours

        self._colorsRequest = 0;
        self.requestColors = function () {
            if (!self.loaded() || !OctoPrint.plugins.impression) return;
            var id = ++self._colorsRequest;
            OctoPrint.plugins.impression
                .colors(self.paletteData())
                .done(function (data) {
                    if (id !== self._colorsRequest) return; // a newer request is on its way
                    self.colorsError(undefined);
                    _.each(self.mixes(), function (mix, i) {
                        var c = data.mixes && data.mixes[i];
                        if (!c) return;
                        if (c.measured) {
                            mix.measuredRgb(c.rgb);
                        } else {
                            mix.predictedRgb(c.rgb);
                        }
                        if (c.predicted_rgb) mix.predictedRgb(c.predicted_rgb);
                    });
                })
                .fail(function (xhr) {
                    if (id !== self._colorsRequest) return;
                    self.colorsError(UI.errorText(xhr));
                });
        };

        // any change to the palette asks the server for the colours, debounced
        self._paletteSignature = ko
            .pureComputed(function () {
                if (!self.loaded()) return "";
                return JSON.stringify(self.paletteData());
            })
            .extend({rateLimit: {timeout: 350, method: "notifyWhenChangesStop"}});
        self._paletteSignature.subscribe(function () {
            self.requestColors();
        });

        // ------------------------------------------------------------ palette editing

        self.addMix = function () {
            var n = self.inlets().length;
            var mix = new Mix(self, {
                name: _.sprintf(gettext("Mix %(number)d"), {
                    number: self.mixes().length + 1
                }),
                ratios: _.map(_.range(n), function () {
                    return 1 / n;
                })
            });
            self.mixes.push(mix);
        };

        self.removeMix = function (mix) {
            if (self.mixes().length <= 1) return;
            self.mixes.remove(mix);
        };

        self.moveMix = function (mix, delta) {
            var list = self.mixes();
            var i = list.indexOf(mix);
            var j = i + delta;
            if (i < 0 || j < 0 || j >= list.length) return;
            self.mixes.splice(i, 1);
            self.mixes.splice(j, 0, mix);
        };
        self.moveMixUp = function (mix) {
            self.moveMix(mix, -1);
        };
        self.moveMixDown = function (mix) {
            self.moveMix(mix, 1);
        };

        self.clearMeasured = function (mix) {
            mix.measured("");
        };

        self.addInlet = function () {
            if (self.inlets().length >= 5) return;
            self.inlets.push(
                new Inlet({
                    name: _.sprintf(gettext("Inlet %(number)d"), {
                        number: self.inlets().length + 1
                    }),
                    color: "#808080"
                })
            );
            _.each(self.mixes(), function (mix) {
                mix.ratios.push(new Ratio(0));
            });
        };

        self.removeInlet = function (inlet) {
            if (self.inlets().length <= 2) return;
            var i = self.inlets.indexOf(inlet);
            if (i < 0) return;
            self.inlets.splice(i, 1);
            _.each(self.mixes(), function (mix) {
                mix.ratios.splice(i, 1);
            });
        };

        self.inletName = function (index) {
            var inlet = self.inlets()[index];
            return inlet ? inlet.name() : "";
        };
        self.inletColor = function (index) {
            var inlet = self.inlets()[index];
            return inlet ? inlet.color() : "#808080";
        };

        self.resetToDefaults = function () {
            var apply = function () {
                self.fromTree($.extend(true, {}, self.defaults()));
            };
            showConfirmationDialog({
                title: gettext("Reset Impression settings?"),
                message: gettext(
                    "All Impression settings in this dialog, the palette included, are set back to their defaults. Nothing is stored until you click Save."
                ),
                proceed: gettext("Reset"),
                onproceed: apply
            });
        };

        // ------------------------------------------------------------ OctoPrint callbacks

        self.onStartup = function () {
            // Report refused saves: OctoPrint's settings dialog stays open silently and has
            // no "save failed" callback for view models, so listen to jQuery's public
            // ajaxError for the settings POST instead of wrapping settingsViewModel.saveData.
            $(document).on("ajaxError", function (event, xhr, request) {
                if (!request || String(request.type).toUpperCase() !== "POST") return;
                if (!/api\/settings(\?|$)/.test(request.url || "")) return;
                if (!self._dirtyAtSave || !xhr || xhr.status !== 400) return;
                var problem = self.markInvalid(UI.errorText(xhr));
                UI.notifyError(gettext("Impression settings not saved"), problem);
            });
        };

        /**
         * The label of the setting the server names (``palette.mixes[0].ratios``) and the
         * field or mix to mark; internal keys are for the log, not for the user.
         */
        self.describeKey = function (key) {
            var m = /^palette\.mixes\[(\d+)\](?:\.(\w+))?$/.exec(key);
            if (m) {
                var index = parseInt(m[1], 10);
                var mix = self.mixes()[index];
                var parts = {
                    ratios: gettext("shares of the inlets"),
                    name: gettext("name"),
                    measured_color: gettext("measured colour"),
                    measured_date: gettext("measurement date")
                };
                var label = _.sprintf(gettext("Mix %(number)d (%(name)s)"), {
                    number: index + 1,
                    name: mix ? mix.name() : "?"
                });
                if (m[2]) label += ", " + (parts[m[2]] || m[2]);
                return {label: label, mix: mix};
            }
            m = /^palette\.inlets\[(\d+)\](?:\.(\w+))?$/.exec(key);
            if (m) {
                var inlet = self.inlets()[parseInt(m[1], 10)];
                return {
                    label: _.sprintf(gettext("Inlet %(number)d (%(name)s)"), {
                        number: parseInt(m[1], 10) + 1,
                        name: inlet ? inlet.name() : "?"
                    }),
                    palette: true
                };
            }
            var named = {
                "palette.inlets": gettext("Inlets"),
                "palette.mixes": gettext("Mixes"),
                placement: gettext("Size and position")
            };
            if (named[key]) return {label: named[key], palette: key.indexOf("palette") === 0};
            var field = self.field(key);
            if (field) return {label: field.label, field: field};
            return {label: key};
        };

        /**
         * Mark the field or mix the server's message names and show it; returns the
         * message to show the user: the field's label and the reason.
         */
        self.markInvalid = function (message) {
            message = message || "";
            var m = /plugins\.impression\.([\w.\[\]]+):\s*([\s\S]*)$/.exec(message);
            if (!m) return message;
            var reason = m[2].trim();
            var about = self.describeKey(m[1]);
            var text = _.sprintf(gettext("%(setting)s: %(reason)s"), {
                setting: about.label,
                reason: reason
            });
            self.saveError(text);
            if (about.mix || about.palette) {
                if (about.mix) {
                    about.mix.invalid(true);
                    about.mix.errorText(reason);
                }
                $('#settings_plugin_impression a[href="#impression_settings_palette"]').tab(
                    "show"
                );
                return text;
            }
            if (!about.field) return text;
            about.field.invalid(true);
            about.field.errorText(reason);
            var element = $(
                '#settings_plugin_impression [data-impression-field="' + about.field.key + '"]'
            );
            var pane = element.closest(".tab-pane").attr("id");
            if (pane) $('#settings_plugin_impression a[href="#' + pane + '"]').tab("show");
            element.find("input, select, textarea").first().focus();
            return text;
        };

        self.onSettingsShown = function () {
            var current = self.pluginSettings();
            if (!current) return;
            // the field types come with the meta data: load the values once they are known
            self.requestMeta().always(function () {
                self.fromTree(ko.mapping.toJS(current));
            });
        };

        self.onSettingsBeforeSave = function () {
            self._dirtyAtSave = false;
            self.saveError(undefined);
            var target = self.pluginSettings();
            if (!self.loaded() || !target) return;
            var before = JSON.stringify(ko.mapping.toJS(target));
            writeBack(target, self.toTree(), "");
            self._dirtyAtSave = before !== JSON.stringify(ko.mapping.toJS(target));
        };

        self.onSettingsHidden = function () {
            self.loaded(false);
        };
    }

    OCTOPRINT_VIEWMODELS.push({
        construct: ImpressionSettingsViewModel,
        name: "impressionSettingsViewModel",
        dependencies: ["settingsViewModel", "loginStateViewModel", "accessViewModel"],
        elements: ["#settings_plugin_impression"]
    });
});
