/*
 * Impression settings: the calibration prints (swatch card, gamut card,
 * retraction and switch-ahead ladders), the picked ladder row and the
 * measured colours of the swatches (typed, or read from a photo).
 *
 * Everything is stored by the plugin's API at once (not by the settings
 * dialog's Save); afterwards the settings are fetched again and the
 * settings tab's working copy reloaded, so a later Save keeps them.
 */
$(function () {
    var UI = window.ImpressionUI;

    // ------------------------------------------------------------------ colour

    var HEX_RE = /^#?([0-9a-fA-F]{6})$/;
    var LAB_RE =
        /^\s*(?:lab\s*\(\s*)?(-?\d+(?:\.\d+)?)\s*[, ]\s*(-?\d+(?:\.\d+)?)\s*[, ]\s*(-?\d+(?:\.\d+)?)\s*\)?\s*$/i;

    /** CIELAB (D65) to "#rrggbb", clipped to sRGB: only for the live swatch. */
    function labToHex(L, a, b) {
        var fy = (L + 16) / 116;
        var fx = fy + a / 500;
        var fz = fy - b / 200;
        var finv = function (t) {
            return t > 6 / 29 ? t * t * t : 3 * (6 / 29) * (6 / 29) * (t - 4 / 29);
        };
        var X = 0.95047 * finv(fx);
        var Y = finv(fy);
        var Z = 1.08883 * finv(fz);
        var lin = [
            3.2404542 * X - 1.5371385 * Y - 0.4985314 * Z,
            -0.969266 * X + 1.8760108 * Y + 0.041556 * Z,
            0.0556434 * X - 0.2040259 * Y + 1.0572252 * Z
        ];
        return (
            "#" +
            _.map(lin, function (c) {
                c = Math.min(1, Math.max(0, c));
                var s = c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
                var v = Math.round(s * 255).toString(16);
                return v.length < 2 ? "0" + v : v;
            }).join("")
        );
    }

    function colorHex(text) {
        text = (text || "").trim();
        var m = HEX_RE.exec(text);
        if (m) return "#" + m[1].toLowerCase();
        m = LAB_RE.exec(text);
        if (m) return labToHex(parseFloat(m[1]), parseFloat(m[2]), parseFloat(m[3]));
        return undefined;
    }

    function labText(lab) {
        return (
            "lab(" +
            _.map(lab, function (v) {
                return Math.round(v * 10) / 10;
            }).join(", ") +
            ")"
        );
    }

    // ------------------------------------------------------------------ rows

    // ``ratios``: only for a gamut card's square that is not a palette mix
    function MeasuredMix(name, ratios) {
        var self = this;
        self.name = name;
        self.ratios = ratios;
        self.predictedHex = ko.observable();
        self.stored = ko.observable(""); // what the palette holds
        self.input = ko.observable("");
        self.deltaE = ko.observable();
        self.date = ko.observable("");
        self.inputError = ko.pureComputed(function () {
            return UI.colorError(self.input());
        });
        self.liveHex = ko.pureComputed(function () {
            return self.inputError() ? undefined : colorHex(self.input());
        });
        self.changed = ko.pureComputed(function () {
            var text = (self.input() || "").trim();
            return text !== "" && !self.inputError() && text !== self.stored();
        });
        self.deltaText = ko.pureComputed(function () {
            var v = self.deltaE();
            return v === undefined || v === null ? "" : UI.formatNumber(v, 1);
        });
    }

    function ImpressionCalibrationViewModel(parameters) {
        var self = this;
        self.settingsViewModel = parameters[0];
        self.loginState = parameters[1];
        self.access = parameters[2];
        self.printerState = parameters[3];
        self.impressionSettings = parameters[4];

        self.kinds = [
            {
                id: "swatches",
                label: gettext("Swatch card"),
                hint: gettext(
                    "One square per palette mix, in the painting's colour order."
                )
            },
            {
                id: "gamut",
                label: gettext("Gamut card"),
                hint: gettext(
                    "Every ratio on a grid of quarter steps, for the mixing model."
                )
            },
            {
                id: "retraction",
                label: gettext("Retraction ladder"),
                hint: gettext("Rows of squares with another early retraction each.")
            },
            {
                id: "switch_single",
                label: gettext("Switch-ahead ladder (single)"),
                hint: gettext(
                    "Stripes switching into a single filament at 5 to 45 points ahead."
                )
            },
            {
                id: "switch_blend",
                label: gettext("Switch-ahead ladder (blend)"),
                hint: gettext("Stripes switching into a blend at 5 to 45 points ahead.")
            }
        ];

        self.busy = ko.observable(false);
        self.jobs = ko.observable({});
        self.shownKind = ko.observable();
        self.mixes = ko.observableArray([]);
        self.refit = ko.observable(false);
        self.refitResult = ko.observable();
        self.calibration = ko.observable(); // the leave-one-out summary
        self.calibrationText = ko.pureComputed(function () {
            return UI.calibrationText(self.calibration());
        });
        self.firstPrintText = ko.pureComputed(function () {
            return UI.gamutCardText(self.jobs().gamut);
        });
        self.storedSettings = ko.observable({});

        var can = function (name) {
            var perms = self.access.permissions;
            return !!(perms && perms[name] && self.loginState.hasPermission(perms[name]));
        };
        self.canMake = ko.pureComputed(function () {
            return can("PLUGIN_IMPRESSION_PREVIEW") && can("FILES_UPLOAD");
        });
        self.canPrint = ko.pureComputed(function () {
            return (
                self.canMake() &&
                can("PRINT") &&
                self.printerState.isOperational() &&
                !self.printerState.isPrinting()
            );
        });
        self.canStore = ko.pureComputed(function () {
            return can("SETTINGS");
        });

        // ------------------------------------------------------------ the key

        self.job = ko.pureComputed(function () {
            var kind = self.shownKind();
            return kind ? self.jobs()[kind] : undefined;
        });
        self.jobTitle = ko.pureComputed(function () {
            var job = self.job();
            var kind = job && _.findWhere(self.kinds, {id: job.kind});
            return kind ? kind.label : "";
        });
        self.jobKey = function () {
            var job = self.job();
            return (job && job.key && job.key.key) || [];
        };
        self.jobSquares = ko.pureComputed(function () {
            return _.filter(self.jobKey(), function (k) {
                return !k.apply;
            });
        });
        self.jobRows = ko.pureComputed(function () {
            return _.filter(self.jobKey(), function (k) {
                return !!k.apply;
            });
        });
        self.bedText = function (box) {
            if (!box) return "";
            return _.sprintf("X %(x0)s–%(x1)s, Y %(y0)s–%(y1)s", {
                x0: UI.formatNumber(box[0], 1),
                x1: UI.formatNumber(box[2], 1),
                y0: UI.formatNumber(box[1], 1),
                y1: UI.formatNumber(box[3], 1)
            });
        };
        self.rowText = function (row) {
            var parts = _.map(row.apply, function (value, key) {
                return key + " = " + value;
            });
            if (row.transition_volume_mm3 !== undefined) {
                parts.push(
                    _.sprintf(gettext("transition %(volume)s mm³"), {
                        volume: UI.formatNumber(row.transition_volume_mm3, 2)
                    })
                );
            }
            return parts.join(", ");
        };
        var storedValue = function (key) {
            var node = self.storedSettings();
            _.each(key.split("."), function (part) {
                node = node && node[part];
            });
            return node;
        };
        self.isCurrentRow = function (row) {
            return _.every(row.apply, function (value, key) {
                return storedValue(key) === value;
            });
        };

        // ------------------------------------------------------------ requests

        // Our own stores fire SettingsUpdated while the dialog is open; we fetch the
        // settings ourselves, so OctoPrint need not ask whether to reload them.
        self._ownStoreUntil = 0;
        self.onSettingsPreventRefresh = function () {
            return Date.now() < self._ownStoreUntil;
        };

        // every call goes through the client component (clientjs/impression.js)
        var client = function () {
            return OctoPrint.plugins.impression;
        };
        var storing = function () {
            // our own stores fire SettingsUpdated: see onSettingsPreventRefresh
            self._ownStoreUntil = Date.now() + 10000;
        };
        var fail = function (title) {
            return function (xhr) {
                UI.notifyError(title, UI.errorText(xhr));
            };
        };

        self.applyState = function (state) {
            self.jobs(state.jobs || {});
            self.calibration(state.calibration);
            if (!self.shownKind() || !self.jobs()[self.shownKind()]) {
                var latest = _.max(_.values(self.jobs()), function (j) {
                    return Date.parse(j.made) || 0;
                });
                self.shownKind(latest && latest.kind ? latest.kind : undefined);
            }
            var byName = {};
            _.each(state.measured || [], function (row) {
                byName[row.name] = row;
            });
            _.each(self.mixes(), function (mix) {
                var row = byName[mix.name];
                if (row) {
                    mix.deltaE(row.delta_e00);
                    mix.date(row.measured_date || "");
                }
            });
        };

        self.loadPalette = function () {
            var tree = self.storedSettings();
            var mixes = (tree.palette && tree.palette.mixes) || [];
            var measurements = (tree.palette && tree.palette.measurements) || [];
            var predicted = {};
            _.each(["swatches", "gamut"], function (kind) {
                var card = self.jobs()[kind];
                _.each((card && card.key && card.key.key) || [], function (sq) {
                    predicted[sq.name] = sq.predicted_hex;
                });
            });
            // A colour typed (or read from a photo) and not stored yet survives
            // the rows being rebuilt, e.g. when a card made a moment ago reports back.
            var typed = {};
            _.each(self.mixes(), function (mix) {
                if (mix.input() !== mix.stored()) typed[mix.name] = mix;
            });
            var row = function (m, ratios) {
                var mix = new MeasuredMix(m.name, ratios);
                mix.stored(m.measured_color || "");
                var kept = typed[m.name];
                mix.input(kept ? kept.input() : m.measured_color || "");
                delete typed[m.name];
                mix.date(m.measured_date || "");
                mix.predictedHex(predicted[m.name]);
                return mix;
            };
            var rows = _.map(mixes, function (m) {
                return row(m);
            });
            _.each(measurements, function (m) {
                rows.push(row(m, m.ratios));
            });
            // a photo's square that is not a palette mix and not stored yet
            _.each(typed, function (mix) {
                if (mix.ratios) rows.push(mix);
            });
            self.mixes(rows);
            if (!OctoPrint.plugins.impression) return;
            // predictions of every mix (also those not on a card made yet)
            var palette = {
                inlets: (tree.palette && tree.palette.inlets) || [],
                mixes: _.map(mixes, function (m) {
                    return _.omit(m, "measured_color", "measured_date");
                }),
                measurements: measurements // the card's squares calibrate these too
            };
            OctoPrint.plugins.impression.colors(palette).done(function (data) {
                _.each(self.mixes(), function (mix, i) {
                    var c = data.mixes && data.mixes[i];
                    if (c) mix.predictedHex(c.rgb);
                });
            });
        };

        self.refresh = function () {
            if (!self.canMake() && !self.canStore()) return $.Deferred().resolve();
            self.storedSettings(
                ko.mapping.toJS(self.settingsViewModel.settings.plugins.impression)
            );
            return client()
                .calibrationState()
                .done(function (state) {
                    self.jobs(state.jobs || {});
                    self.loadPalette();
                    self.applyState(state);
                })
                .fail(fail(gettext("Calibration")));
        };

        /** After the API stored settings: fetch them, reload the tab's working copy. */
        self.settingsStored = function () {
            var tab = self.impressionSettings;
            var before = tab && tab.pluginSettings && ko.mapping.toJS(tab.pluginSettings());
            return self.settingsViewModel.requestData().done(function () {
                if (before && tab.loaded && tab.loaded()) {
                    // what was typed in the dialog and not saved stays
                    tab.reloadStored(before, ko.mapping.toJS(tab.pluginSettings()));
                }
                self.refresh();
            });
        };

        self.make = function (kind, print) {
            self.busy(true);
            client()
                .calibrationJob(kind, print)
                .done(function (body) {
                    var jobs = _.clone(self.jobs());
                    jobs[kind] = {
                        kind: kind,
                        path: body.path,
                        key: body.key,
                        made: new Date().toISOString().substr(0, 19),
                        estimated_print_time_s: body.estimated_print_time_s,
                        filament_mm: body.filament_mm
                    };
                    self.jobs(jobs);
                    self.shownKind(kind);
                    new PNotify({
                        title: gettext("Calibration print made"),
                        text: _.escape(
                            _.sprintf(
                                body.printing
                                    ? gettext("%(path)s is printing (about %(time)s).")
                                    : gettext(
                                          "%(path)s is in the file list (about %(time)s)."
                                      ),
                                {
                                    path: body.path,
                                    time: UI.formatDuration(body.estimated_print_time_s)
                                }
                            )
                        ),
                        type: "success"
                    });
                    if (kind === "swatches") self.loadPalette();
                    self.refresh();
                })
                .fail(fail(gettext("Could not make the calibration print")))
                .always(function () {
                    self.busy(false);
                });
        };

        self.useRow = function (row) {
            self.busy(true);
            storing();
            client()
                .calibrationApply(row.apply)
                .done(function () {
                    new PNotify({
                        title: gettext("Setting stored"),
                        text: _.escape(self.rowText(row)),
                        type: "success"
                    });
                    self.settingsStored();
                })
                .fail(fail(gettext("Could not store the row's setting")))
                .always(function () {
                    self.busy(false);
                });
        };

        // entries to store, those that are not colours too (Store then says which)
        self.changedCount = ko.pureComputed(function () {
            return _.filter(self.mixes(), function (m) {
                return m.changed() || !!m.inputError();
            }).length;
        });

        self.storeMeasured = function () {
            // an entry that is not a colour is not left out without a word
            var invalid = _.filter(self.mixes(), function (m) {
                return !!m.inputError();
            });
            if (invalid.length) return UI.notifyNotColours(invalid);
            var colors = {};
            var squares = [];
            _.each(self.mixes(), function (m) {
                if (!m.changed()) return;
                colors[m.name] = m.input().trim();
                if (m.ratios) squares.push({name: m.name, ratios: m.ratios});
            });
            self.busy(true);
            storing();
            client()
                .calibrationMeasure(colors, self.refit(), undefined, squares)
                .done(function (body) {
                    self.calibration(body.calibration);
                    _.each(body.compare || [], function (row) {
                        var mix = _.findWhere(self.mixes(), {name: row.name});
                        if (mix) mix.deltaE(row.delta_e00);
                    });
                    self.refitResult(body.refit ? UI.refitText(body.refit) : undefined);
                    new PNotify({
                        title: gettext("Measured colours stored"),
                        text: _.escape(
                            _.sprintf(
                                ngettext(
                                    "%(count)d mix measured.",
                                    "%(count)d mixes measured.",
                                    _.size(colors)
                                ),
                                {count: _.size(colors)}
                            )
                        ),
                        type: "success"
                    });
                    self.settingsStored();
                })
                .fail(fail(gettext("Could not store the measured colours")))
                .always(function () {
                    self.busy(false);
                });
        };

        // ------------------------------------------------------------ photo

        self.photoFile = undefined;
        self.photoUrl = ko.observable();
        self.rectifiedUrl = ko.observable();
        self.pickCorners = ko.observable(false);
        self.corners = ko.observableArray([]); // photo pixels
        self.referenceColor = ko.observable("#ffffff");
        self.referenceHex = ko.pureComputed(function () {
            return colorHex(self.referenceColor());
        });
        self.imageScale = ko.observable(1); // shown px per photo px

        self.pickCorners.subscribe(function () {
            self.corners([]);
        });

        self.photoChosen = function (data, event) {
            var file = event.target.files && event.target.files[0];
            if (self.photoUrl()) URL.revokeObjectURL(self.photoUrl());
            self.photoFile = file;
            self.corners([]);
            self.rectifiedUrl(undefined);
            self.photoUrl(file ? URL.createObjectURL(file) : undefined);
        };

        self.cornerMarks = ko.pureComputed(function () {
            var scale = self.imageScale();
            return _.map(self.corners(), function (c) {
                return {left: c[0] * scale + "px", top: c[1] * scale + "px"};
            });
        });

        self.photoClicked = function (data, event) {
            var img = event.target;
            if (!img.naturalWidth) return;
            var scale = img.clientWidth / img.naturalWidth;
            self.imageScale(scale);
            if (!self.pickCorners() || self.corners().length >= 4) return;
            var rect = img.getBoundingClientRect();
            self.corners.push([
                Math.round((event.clientX - rect.left) / scale),
                Math.round((event.clientY - rect.top) / scale)
            ]);
        };

        self.measurePhoto = function () {
            if (!self.photoFile) return;
            var extra = {reference_color: self.referenceColor() || "#ffffff"};
            if (self.pickCorners() && self.corners().length === 4) {
                extra.corners = _.map(self.corners(), function (c) {
                    return c.join(",");
                }).join(";");
            }
            self.busy(true);
            client()
                .calibrationPhoto(self.photoFile, extra)
                .done(function (result) {
                    var body = result[0];
                    self.rectifiedUrl(body.preview);
                    var img = $("#impression_calibration .impression-cal-photo-img")[0];
                    if (img && img.naturalWidth) {
                        self.imageScale(img.clientWidth / img.naturalWidth);
                    }
                    self.corners(body.corners_px || []);
                    var used = 0;
                    _.each(body.squares || [], function (sq) {
                        var mix = _.findWhere(self.mixes(), {name: sq.name});
                        if (!mix && sq.ratios) {
                            // a gamut card's square that is not a palette mix
                            mix = new MeasuredMix(sq.name, sq.ratios);
                            mix.predictedHex(sq.predicted_hex);
                            self.mixes.push(mix);
                        }
                        if (!mix) return;
                        mix.input(labText(sq.lab));
                        mix.deltaE(sq.delta_e00);
                        used += 1;
                    });
                    new PNotify({
                        title: gettext("Photo read"),
                        text: _.escape(
                            _.sprintf(
                                ngettext(
                                    "%(count)d swatch read; check it and store the measured colour.",
                                    "%(count)d swatches read; check them and store the measured colours.",
                                    used
                                ),
                                {count: used}
                            )
                        ),
                        type: "info"
                    });
                })
                .fail(function (result) {
                    var xhr = _.isArray(result) ? result[0] : result;
                    UI.notifyError(
                        gettext("Could not read the photo"),
                        UI.errorText(xhr)
                    );
                })
                .always(function () {
                    self.busy(false);
                });
        };

        // ------------------------------------------------------------ lifecycle

        self.onSettingsShown = function () {
            self.refitResult(undefined);
            self.mixes([]); // a colour typed and not stored is dropped with the dialog
            self.refresh();
        };
    }

    OCTOPRINT_VIEWMODELS.push({
        construct: ImpressionCalibrationViewModel,
        name: "impressionCalibrationViewModel",
        dependencies: [
            "settingsViewModel",
            "loginStateViewModel",
            "accessViewModel",
            "printerStateViewModel",
            "impressionSettingsViewModel"
        ],
        elements: ["#impression_calibration"]
    });
});
