/*
 * Impression preview tab: the result on show, a part the tab's view model drives
 * (impression_preview.js). It holds the preview's result as its parts arrive and
 * everything shown from it: the colour plans of both rendering intents, the
 * toolpath canvas (drawn by ImpressionUI.drawToolpath) with its view options, the
 * predicted print and the job's figures.
 *
 * Loaded after impression_common.js and before impression_preview.js (see get_assets).
 */
(function (UI) {
    /**
     * The preview's result and its views.
     *
     * @param {Array} intents the rendering intents ({id, name}) in the order shown
     * @param {Function} intentName an intent's display name by id
     * @param {Function} resultPath observable: the image the result is of
     */
    UI.PreviewResult = function (intents, intentName, resultPath) {
        var self = this;

        self.result = ko.observable(undefined);
        self._parts = {}; // names of the parts of the running preview shown so far

        /** Forget the result (a new preview starts). */
        self.clear = function () {
            self._parts = {};
            self.result(undefined);
        };

        self.layerIndex = ko.observable(0);
        self.hiddenMixes = ko.observable({});
        self.showTravels = ko.observable(true);
        self.showExcluded = ko.observable(true);
        self.zoom = ko.observable(1);
        self.zoomLevels = [1, 2, 4, 8];
        self.zoomText = function (level) {
            return _.sprintf(gettext("Zoom %(factor)d×"), {factor: level});
        };

        self.toolpath = ko.pureComputed(function () {
            var r = self.result();
            return r && r.toolpath;
        });
        self.planPng = ko.pureComputed(function () {
            var r = self.result();
            return r && r.plan_png;
        });
        // Both rendering intents' colour plans of the picture, in a fixed order
        // (perceptual | colorimetric); the one the preview's job used is "chosen".
        self.intentPlans = ko.pureComputed(function () {
            var r = self.result();
            var plans = (r && r.intents) || [];
            if (!plans.length) return [];
            var chosen = plans[0].intent;
            var ordered = _.sortBy(plans, function (p) {
                var i = _.pluck(intents, "id").indexOf(p.intent);
                return i < 0 ? intents.length : i;
            });
            return _.map(ordered, function (p) {
                return {
                    intent: p.intent,
                    name: intentName(p.intent),
                    png: p.plan_png,
                    chosen: p.intent === chosen,
                    figures: _.sprintf(
                        ngettext(
                            "Mean ΔE00 %(delta)s · lightness r %(r)s · %(mixes)s mix",
                            "Mean ΔE00 %(delta)s · lightness r %(r)s · %(mixes)s mixes",
                            p.mixes
                        ),
                        {
                            delta: UI.formatNumber(p.mean_delta_e00, 1),
                            r: UI.formatNumber(p.lightness_r, 2),
                            mixes: UI.formatNumber(p.mixes)
                        }
                    )
                };
            });
        });
        /** Preview (and then slice) with the intent of a compared plan. */
        // (mixing-chamber lag included), or its ΔE00 against the image as a heat map.
        self.predictedView = ko.observable("print");
        self.predicted = ko.pureComputed(function () {
            var r = self.result();
            return (r && r.predicted) || undefined;
        });
        self.predictedPng = ko.pureComputed(function () {
            var p = self.predicted();
            if (!p) return undefined;
            return self.predictedView() === "heatmap" ? p.heatmap_png : p.top_png;
        });
        self.predictedText = ko.pureComputed(function () {
            var p = self.predicted();
            if (!p) return "";
            if (self.predictedView() === "heatmap") {
                return _.sprintf(
                    gettext("Green: the print matches the image; red: ΔE00 of %(max)s or more."),
                    {max: UI.formatNumber(p.heatmap_max_delta_e, 0)}
                );
            }
            return _.sprintf(
                gettext(
                    "Top layer against the image: ΔE00 %(mean)s on average, %(p95)s at the 95th percentile; %(coverage)s %% covered; %(wrong)s mm² in a transition colour."
                ),
                {
                    mean: UI.formatNumber(p.delta_e_mean, 1),
                    p95: UI.formatNumber(p.delta_e_p95, 1),
                    coverage: UI.formatNumber(100 * (p.coverage || 0), 1),
                    wrong: UI.formatNumber(p.wrong_color_mm2 || 0, 0)
                }
            );
        });
        self.originalUrl = ko.pureComputed(function () {
            var r = self.result();
            if (r && r.source && r.source.download_url) return r.source.download_url;
            var path = resultPath();
            return path ? OctoPrint.files.downloadPath("local", path) : undefined;
        });
        self.layers = ko.pureComputed(function () {
            var tp = self.toolpath();
            return _.map((tp && tp.layers) || [], function (layer, i) {
                return {
                    index: i,
                    name: _.sprintf(gettext("Layer %(number)d (Z %(z)s mm)"), {
                        number: i + 1,
                        z: UI.formatNumber(layer.z_mm, 2)
                    })
                };
            });
        });
        self.mixes = ko.pureComputed(function () {
            var tp = self.toolpath();
            return _.map((tp && tp.mixes) || [], function (mix) {
                var toggle = {
                    index: mix.index,
                    name: mix.name,
                    rgb: mix.rgb,
                    measured: mix.measured,
                    visible: ko.pureComputed({
                        read: function () {
                            return !self.hiddenMixes()[mix.index];
                        },
                        write: function (value) {
                            var hidden = _.clone(self.hiddenMixes());
                            if (value) {
                                delete hidden[mix.index];
                            } else {
                                hidden[mix.index] = true;
                            }
                            self.hiddenMixes(hidden);
                        }
                    })
                };
                toggle.toggle = function () {
                    toggle.visible(!toggle.visible());
                };
                return toggle;
            });
        });

        self._showResult = function (result) {
            var fresh = !self.toolpath(); // the toolpath part kept the view options
            if (fresh) {
                self.layerIndex(0);
                self.hiddenMixes({});
                self.zoom(1);
            }
            self.result(result);
            self._parts = {};
            self.redraw();
        };

        /** Show the parts of a running preview that arrived (``{name: {key: value}}``). */
        self._showParts = function (parts) {
            var first = _.isEmpty(self._parts);
            var merged = _.extend({}, self.result() || {});
            _.each(parts, function (part, name) {
                self._parts[name] = true;
                _.extend(merged, part);
            });
            if (first) {
                self.layerIndex(0);
                self.hiddenMixes({});
                self.zoom(1);
            }
            self.result(merged);
            setTimeout(self.redraw, 0);
        };

        self.redraw = function () {
            var tp = self.toolpath();
            var canvas = document.getElementById("impression_toolpath_canvas");
            if (!tp || !canvas || !$(canvas).is(":visible")) return;
            UI.drawToolpath(canvas, tp, {
                layer: self.layerIndex(),
                hiddenMixes: self.hiddenMixes(),
                travels: self.showTravels(),
                excluded: self.showExcluded(),
                zoom: self.zoom(),
                // the points only show apart when zoomed in
                points: self.zoom() >= 4
            });
        };
        ko.computed(function () {
            // redraw on every view option change
            self.layerIndex();
            self.hiddenMixes();
            self.showTravels();
            self.showExcluded();
            self.zoom();
            setTimeout(self.redraw, 0);
        });

        // ------------------------------------------------------------ stats

        self.stats = ko.pureComputed(function () {
            var r = self.result();
            return r && r.stats;
        });

        self.mixOrder = ko.pureComputed(function () {
            var stats = self.stats();
            var tp = self.toolpath();
            if (!stats) return [];
            var byName = {};
            _.each((tp && tp.mixes) || [], function (mix) {
                byName[mix.name] = mix;
            });
            return _.map(stats.mix_order || [], function (name, i) {
                var mix = byName[name];
                return {name: name, rgb: mix ? mix.rgb : "#cccccc", first: i === 0};
            });
        });

        self.statRows = ko.pureComputed(function () {
            var s = self.stats();
            if (!s) return [];
            var rows = [
                [
                    gettext("Size"),
                    _.sprintf(gettext("%(width)s × %(height)s mm"), {
                        width: UI.formatNumber(s.width_mm, 1),
                        height: UI.formatNumber(s.height_mm, 1)
                    })
                ],
                [
                    gettext("Print grid"),
                    s.grid
                        ? _.sprintf(gettext("%(rows)s × %(cols)s cells"), {
                              rows: UI.formatNumber(s.grid[0]),
                              cols: UI.formatNumber(s.grid[1])
                          })
                        : "–"
                ],
                [gettext("Colour switches"), UI.formatNumber(s.switches)],
                [gettext("Points extruded"), UI.formatNumber(s.points_extruded)],
                [gettext("Points excluded"), UI.formatNumber(s.points_excluded)],
                [gettext("Path breaks"), UI.formatNumber(s.breaks)],
                [gettext("Travel"), UI.formatLength(s.travel_mm)],
                [gettext("Extruded path"), UI.formatLength(s.extrude_mm)],
                [gettext("Estimated print time"), UI.formatDuration(s.estimated_time_s)]
            ];
            return _.map(rows, function (row) {
                return {label: row[0], value: row[1]};
            });
        });

        self.filamentRows = ko.pureComputed(function () {
            var s = self.stats();
            if (!s || !s.filament_mm) return [];
            return _.map(_.keys(s.filament_mm), function (inlet) {
                return {label: inlet, value: UI.formatLength(s.filament_mm[inlet])};
            });
        });

        self.purgeText = ko.pureComputed(function () {
            var s = self.stats();
            if (!s || s.purge_waste_avoided_mm3 === undefined) return "";
            return _.sprintf(
                gettext(
                    "%(volume)s mm³ of filament not wasted: a purge tower would flush about %(per)s mm³ at each of the %(switches)s colour switches."
                ),
                {
                    volume: UI.formatNumber(s.purge_waste_avoided_mm3),
                    per: UI.formatNumber(s.purge_volume_per_switch_mm3),
                    switches: UI.formatNumber(s.switches)
                }
            );
        });
    };
})(window.ImpressionUI);
