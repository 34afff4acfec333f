/*
 * Impression settings tab: its fields. How each scalar setting is presented
 * (label, unit, step, help: the label tables), the field objects the tab binds
 * and the helpers that move values between the working copy and OctoPrint's
 * ko.mapping observables.
 *
 * Loaded after impression_common.js and before impression_settings.js (see
 * get_assets); it adds window.ImpressionUI.settings.
 */
(function (UI) {
    // How the tab presents each scalar setting: label, unit, input step, help and,
    // for a choice, the view model's list of display names. Its type, range and
    // allowed choices come from the server (GET /api/plugin/impression "schema",
    // built from core/config.py), so they are declared once.
    function fieldSpecs() {
        var mm = gettext("mm");
        var mms = gettext("mm/s");
        var degC = gettext("°C");
        var points = gettext("points");
        return {
            print: [
                {
                    key: "print.line_width_mm",
                    label: gettext("Line width"),
                    unit: mm,
                    step: 0.01,
                    help: gettext(
                        "One extruded line; the print grid's cell is half of it."
                    )
                },
                {
                    key: "print.layer_height_mm",
                    label: gettext("Layer height"),
                    unit: mm,
                    step: 0.01
                },
                {
                    key: "print.first_layer_height_mm",
                    label: gettext("First layer height"),
                    unit: mm,
                    step: 0.01
                },
                {key: "print.layers", label: gettext("Layers"), step: 1},
                {
                    key: "print.nozzle_temp_c",
                    label: gettext("Nozzle temperature"),
                    unit: degC,
                    step: 1
                },
                {
                    key: "print.bed_temp_c",
                    label: gettext("Bed temperature"),
                    unit: degC,
                    step: 1
                },
                {
                    key: "print.print_speed_mm_s",
                    label: gettext("Print speed"),
                    unit: mms,
                    step: 1
                },
                {
                    key: "print.first_layer_speed_mm_s",
                    label: gettext("First layer speed"),
                    unit: mms,
                    step: 1
                },
                {
                    key: "print.travel_speed_mm_s",
                    label: gettext("Travel speed"),
                    unit: mms,
                    step: 1
                },
                {
                    key: "print.filament_diameter_mm",
                    label: gettext("Filament diameter"),
                    unit: mm,
                    step: 0.01
                },
                {
                    key: "print.flow",
                    label: gettext("Flow multiplier"),
                    step: 0.01
                },
                {
                    key: "print.prime_line",
                    label: gettext("Print a prime line first")
                }
            ],
            retraction: [
                {
                    key: "retraction.points",
                    label: gettext("Retract ahead of a path's end"),
                    unit: points,
                    step: 1,
                    help: gettext(
                        "Retraction starts this many points before the end of each path, so no blob is left where it stops (the paper: 15)."
                    )
                },
                {
                    key: "retraction.length_mm",
                    label: gettext("Retraction length"),
                    unit: mm,
                    step: 0.1
                },
                {
                    key: "retraction.speed_mm_s",
                    label: gettext("Retraction speed"),
                    unit: mms,
                    step: 1
                },
                {
                    key: "retraction.z_hop_mm",
                    label: gettext("Z-hop"),
                    unit: mm,
                    step: 0.05
                }
            ],
            switch_ahead: [
                {
                    key: "switch_ahead.points_single",
                    label: gettext("Switch ahead to a single filament"),
                    unit: points,
                    step: 1,
                    help: gettext(
                        "The next mix is commanded this many points before the current one ends, so the mixing chamber has flushed when the colour changes (the paper: 15)."
                    )
                },
                {
                    key: "switch_ahead.points_mixed",
                    label: gettext("Switch ahead to a mixed colour"),
                    unit: points,
                    step: 1,
                    help: gettext(
                        "Blends need longer to settle in the chamber (the paper: 35)."
                    )
                },
                {
                    key: "switch_ahead.transition_volume_mm3",
                    label: gettext("Transition volume"),
                    unit: gettext("mm³"),
                    step: 0.1,
                    help: gettext(
                        "If set, replaces both point counts: the switch is made this volume ahead. Leave empty to use the points."
                    )
                }
            ],
            image: [
                {
                    key: "image.k",
                    label: gettext("Colours in the plan"),
                    step: 1,
                    help: gettext(
                        "How many colour regions the image is clustered into (2 to 16)."
                    )
                },
                {
                    key: "image.palette_mode",
                    label: gettext("Palette mode"),
                    choices: "paletteModes"
                },
                {
                    key: "image.superpixel_size_px",
                    label: gettext("Superpixel size"),
                    unit: gettext("cells"),
                    step: 1
                },
                {
                    key: "image.compactness",
                    label: gettext("Superpixel compactness"),
                    step: 0.5
                },
                {
                    key: "image.edge_contrast",
                    label: gettext("Split superpixels across edges of"),
                    step: 1,
                    help: gettext(
                        "A superpixel holding two colours at least this different (CIELAB, lightness counted twice) is cut along the edge between them, so thin strokes, vessels and stars keep colours of their own. 0: off."
                    )
                },
                {
                    key: "image.dither",
                    label: gettext("Dither between mixes"),
                    help: gettext(
                        "Neighbouring superpixels alternate between their two nearest mixes so that the colour in between shows from a distance. Replaces the smoothing and the look-alike merge; more regions, more travel."
                    )
                },
                {
                    key: "image.min_area_mm2",
                    label: gettext("Smallest region"),
                    unit: gettext("mm²"),
                    step: 0.1
                },
                {
                    key: "image.border_cost",
                    label: gettext("Smoothing (border cost)"),
                    step: 1,
                    help: gettext(
                        "Along soft gradients neighbouring superpixels take a neighbour's colour when it renders them almost as well: less speckle, fewer regions, less travel, while stars on a dark sky stay. 0: off."
                    )
                },
                {
                    key: "image.merge_area_mm2",
                    label: gettext("Merge look-alike regions up to"),
                    unit: gettext("mm²"),
                    step: 1,
                    help: gettext(
                        "A region up to this size takes a neighbour's colour when that colour renders it almost as well as its own: fewer regions, less travel, while stars on a dark sky stay. At most the smallest region: off."
                    )
                },
                {
                    key: "image.merge_max_error",
                    label: gettext("Colour error a merge may add"),
                    unit: gettext("ΔE00"),
                    step: 0.5,
                    help: gettext(
                        "How much worse, on average per cell, the neighbour's colour may render a region that merges (lightness differences count 2.5 times)."
                    )
                },
                {
                    key: "image.auto_step",
                    label: gettext("Ratio step of the automatic palette"),
                    step: 0.05
                },
                {
                    key: "image.max_pixels",
                    label: gettext("Largest image"),
                    unit: gettext("pixels"),
                    step: 1000000
                },
                {key: "image.seed", label: gettext("Random seed"), step: 1},
                {
                    key: "toolpath.strategy",
                    label: gettext("Toolpath strategy"),
                    choices: "strategies"
                },
                {
                    key: "toolpath.walk_lookahead",
                    label: gettext("Walker looks ahead (5×5)")
                },
                {
                    key: "toolpath.walk_max_back_steps",
                    label: gettext("Walker back steps at a dead end"),
                    step: 1
                }
            ],
            placement: [
                {
                    key: "placement.width_mm",
                    label: gettext("Painting width"),
                    unit: mm,
                    step: 1,
                    help: gettext(
                        "Give the width or the height (the aspect ratio is kept); leave both empty to fit the bed."
                    )
                },
                {
                    key: "placement.height_mm",
                    label: gettext("Painting height"),
                    unit: mm,
                    step: 1
                },
                {
                    key: "placement.fit_margin_mm",
                    label: gettext("Margin when fitted to the bed"),
                    unit: mm,
                    step: 1
                },
                {
                    key: "placement.center_x_mm",
                    label: gettext("Centre X"),
                    unit: mm,
                    step: 1,
                    help: gettext("Leave empty to centre the painting on the bed.")
                },
                {
                    key: "placement.center_y_mm",
                    label: gettext("Centre Y"),
                    unit: mm,
                    step: 1
                },
                {
                    key: "placement.mirror",
                    label: gettext("Mirror left to right")
                }
            ],
            machine: [
                {
                    key: "machine.dialect",
                    label: gettext("Firmware dialect"),
                    choices: "dialects"
                },
                {
                    key: "machine.first_vtool",
                    label: gettext("First virtual tool"),
                    step: 1
                },
                {
                    key: "machine.bed_width_mm",
                    label: gettext("Bed width"),
                    unit: mm,
                    step: 1
                },
                {
                    key: "machine.bed_depth_mm",
                    label: gettext("Bed depth"),
                    unit: mm,
                    step: 1
                },
                {
                    key: "machine.max_height_mm",
                    label: gettext("Maximum height"),
                    unit: mm,
                    step: 1
                },
                {
                    key: "machine.max_temp_c",
                    label: gettext("Highest allowed temperature"),
                    unit: degC,
                    step: 1
                },
                {
                    key: "machine.start_gcode",
                    label: gettext("Start G-code")
                },
                {key: "machine.end_gcode", label: gettext("End G-code")},
                {
                    key: "machine.after_print_mix",
                    label: gettext("Mix after a print"),
                    line: true,
                    placeholder: gettext("firmware default"),
                    help: gettext(
                        "What T0 extrudes once a painting ends or is cancelled: one ratio per inlet, e.g. 1:0:0. Leave empty for the firmware's defaults (T0 is inlet 1 alone)."
                    )
                }
            ]
        };
    }

    function getPath(tree, key) {
        return _.reduce(
            key.split("."),
            function (node, part) {
                return node === undefined || node === null ? undefined : node[part];
            },
            tree
        );
    }

    function setPath(tree, key, value) {
        var parts = key.split(".");
        var node = tree;
        for (var i = 0; i < parts.length - 1; i++) {
            if (!_.isPlainObject(node[parts[i]])) node[parts[i]] = {};
            node = node[parts[i]];
        }
        node[parts[parts.length - 1]] = value;
    }

    /** The value of an input as the type the server expects. */
    function toTyped(type, value) {
        if (type === "bool") return !!value;
        if (type === "text" || type === "choice")
            return value === undefined || value === null ? "" : String(value);
        if (value === undefined || value === null || String(value).trim() === "") {
            // empty: "no value" where allowed, else null so the server names the field
            return null;
        }
        var number = Number(String(value).replace(",", "."));
        if (isNaN(number)) return String(value); // refused by the server, naming the field
        if (type === "int" && Math.round(number) === number) return Math.round(number);
        return number;
    }

    /** Write a plain tree into the ko.mapping observables of the settings view model. */
    function writeBack(target, value, where) {
        _.each(value, function (v, k) {
            var path = where ? where + "." + k : k;
            if (!target || !(k in target)) {
                log.warn("Impression: no setting " + path + " to write to");
                return;
            }
            if (_.isPlainObject(v) && !ko.isObservable(target[k])) {
                writeBack(target[k], v, path);
            } else if (ko.isObservable(target[k])) {
                target[k](v);
            }
        });
    }

    function Field(spec, vm) {
        var self = this;
        _.extend(self, spec);
        // every property the template reads must exist (knockout's with-scope)
        self.unit = spec.unit || "";
        self.help = spec.help || "";
        self.step = spec.step || null;
        self.line = !!spec.line; // a one-line text (a mix), not a block of G-code
        self.placeholder = spec.placeholder || "";
        self.id = "impression_setting_" + spec.key.replace(/\./g, "_");
        self.value = ko.observable();
        self.invalid = ko.observable(false);
        self.errorText = ko.observable(""); // the server's reason after a refused save
        // from the server's schema (core/config.py): "int", "float", "optfloat"
        // (a number or empty), "bool", "choice" or "text"; undefined until it is known
        self.type = ko.observable(undefined);
        self.min = ko.observable(null);
        self.max = ko.observable(null);
        self.allowed = ko.observable(undefined); // the choices the server accepts
        var names = spec.choices ? vm[spec.choices] : undefined;
        self.options = ko.pureComputed(function () {
            var list = ko.unwrap(names) || [];
            var allowed = self.allowed();
            if (!allowed) return list;
            // in the server's order; a choice without a display name shows its id
            return _.map(allowed, function (id) {
                return _.find(list, {id: id}) || {id: id, name: id};
            });
        });
        self.applySchema = function (entry) {
            if (!entry) {
                log.warn("Impression: the server knows no setting " + spec.key);
                self.type(undefined);
                return;
            }
            self.type(entry.type === "float" && entry.optional ? "optfloat" : entry.type);
            self.min(entry.min === undefined ? null : entry.min);
            self.max(entry.max === undefined ? null : entry.max);
            self.allowed(entry.choices || undefined);
        };
        self.rangeText = ko.pureComputed(function () {
            var lo = self.min(),
                hi = self.max();
            if (lo === null || hi === null) return "";
            return _.sprintf(gettext("%(min)s to %(max)s"), {
                min: UI.formatNumber(lo, 3),
                max: UI.formatNumber(hi, 3)
            });
        });
        self.defaultText = ko.pureComputed(function () {
            var d = getPath(vm.defaults(), spec.key);
            var type = self.type();
            if (d === undefined || type === "text" || type === "bool") return "";
            if (d === null) return gettext("Default: empty");
            if (type === "choice") {
                var option = _.find(self.options(), {id: d});
                d = option ? option.name : d;
            } else if (_.isNumber(d)) {
                d = UI.formatNumber(d, 3);
            }
            return _.sprintf(gettext("Default: %(value)s"), {value: d});
        });
        // number inputs show no digit grouping: large numbers are repeated grouped
        self.groupedText = ko.pureComputed(function () {
            var type = self.type();
            if (type !== "int" && type !== "float" && type !== "optfloat") return "";
            var v = Number(String(self.value() === null ? "" : self.value()).replace(",", "."));
            if (!isFinite(v) || Math.abs(v) < 10000) return "";
            return "= " + UI.formatNumber(v, 3);
        });
        self.value.subscribe(function () {
            self.invalid(false);
            self.errorText("");
        });
    }

    UI.settings = _.extend(UI.settings || {}, {
        fieldSpecs: fieldSpecs,
        getPath: getPath,
        setPath: setPath,
        toTyped: toTyped,
        writeBack: writeBack,
        Field: Field
    });
})(window.ImpressionUI);
