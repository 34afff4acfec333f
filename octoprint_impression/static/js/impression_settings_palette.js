/*
 * Impression settings tab: the palette editor's model (inlets, mixes and their
 * ratios), edited as a plain working copy and written back on save.
 *
 * Loaded after impression_common.js and before impression_settings.js (see
 * get_assets); it adds window.ImpressionUI.settings.
 */
(function (UI) {
    function Inlet(data) {
        this.name = ko.observable(data.name || "");
        this.color = ko.observable(UI.hexOf(data.color) || "#808080");
    }

    function Ratio(percent) {
        this.percent = ko.observable(percent);
    }

    function Mix(vm, data) {
        var self = this;
        var ratios = data.ratios || [];
        var total = _.reduce(
            ratios,
            function (a, b) {
                return a + Number(b || 0);
            },
            0
        );

        self.name = ko.observable(data.name || "");
        self.ratios = ko.observableArray(
            _.map(ratios, function (r) {
                return new Ratio(total > 0 ? Math.round((r / total) * 1000) / 10 : 0);
            })
        );
        self.measured = ko.observable(data.measured_color || "");
        self.measuredDate = ko.observable(data.measured_date || null);
        self.invalid = ko.observable(false); // named by a refused save
        self.errorText = ko.observable(""); // the server's reason
        self.predictedRgb = ko.observable(undefined);
        self.measuredRgb = ko.observable(undefined);

        // the stored ratios are kept as they were unless the user edits them
        self._originalRatios = ratios.slice();
        self._originalPercents = self.percents();

        self.total = ko.pureComputed(function () {
            return _.reduce(
                self.ratios(),
                function (a, r) {
                    return a + (Number(r.percent()) || 0);
                },
                0
            );
        });
        self.totalText = ko.pureComputed(function () {
            return _.sprintf(gettext("%(total)s %% in total"), {
                total: UI.formatNumber(self.total(), 1)
            });
        });
        self.totalOff = ko.pureComputed(function () {
            return Math.abs(self.total() - 100) > 0.05;
        });
        self.measuredError = ko.pureComputed(function () {
            return UI.colorError(self.measured());
        });
        self.swatchColor = ko.pureComputed(function () {
            if (self.measured() && !self.measuredError()) {
                return (
                    self.measuredRgb() ||
                    UI.hexOf(self.measured()) ||
                    self.predictedRgb() ||
                    "#cccccc"
                );
            }
            return self.predictedRgb() || "#cccccc";
        });
        self.swatchTitle = ko.pureComputed(function () {
            if (self.measured() && !self.measuredError()) {
                return _.sprintf(gettext("Measured colour %(color)s"), {
                    color: self.measured()
                });
            }
            return _.sprintf(gettext("Predicted colour %(color)s"), {
                color: self.predictedRgb() || "?"
            });
        });
        self.swatchKind = ko.pureComputed(function () {
            return self.measured() && !self.measuredError()
                ? gettext("measured")
                : gettext("predicted");
        });
        self.measuredPicker = ko.pureComputed({
            read: function () {
                return (
                    UI.hexOf(self.measured()) ||
                    self.measuredRgb() ||
                    self.predictedRgb() ||
                    "#808080"
                );
            },
            write: function (value) {
                self.measured(value);
            }
        });
        self.measuredDateText = ko.pureComputed(function () {
            var date = self.measuredDate();
            return date ? _.sprintf(gettext("measured %(date)s"), {date: date}) : "";
        });
        self.measured.subscribe(function () {
            self.measuredDate(self.measured() ? UI.today() : null);
            self.measuredRgb(undefined);
        });
    }

    Mix.prototype.clearInvalid = function () {
        this.invalid(false);
        this.errorText("");
        return true; // let knockout keep the event's default action
    };

    Mix.prototype.percents = function () {
        return _.map(this.ratios(), function (r) {
            return Number(r.percent()) || 0;
        });
    };

    Mix.prototype.toData = function () {
        var percents = this.percents();
        var ratios =
            _.isEqual(percents, this._originalPercents) &&
            this._originalRatios.length === percents.length
                ? this._originalRatios.slice()
                : _.map(percents, function (p) {
                      return Math.round(p * 10) / 1000;
                  });
        var measured = (this.measured() || "").trim();
        return {
            name: this.name(),
            ratios: ratios,
            measured_color: measured ? measured : null,
            measured_date: measured ? this.measuredDate() || UI.today() : null
        };
    };

    UI.settings = _.extend(UI.settings || {}, {Inlet: Inlet, Ratio: Ratio, Mix: Mix});
})(window.ImpressionUI);
