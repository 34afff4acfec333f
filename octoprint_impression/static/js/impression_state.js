/*
 * Impression in OctoPrint's State panel, where a user looks before printing.
 *
 * OctoPrint lists the filament of each tool of the selected file's analysis; an
 * Impression job prints every mix through one nozzle ("Tool 0"), so this adds the
 * use of each inlet's filament (the analysis' "impression.inlets", written by the
 * slicer) below it, and the mix delivery check of the selected file: a warning with
 * the fixes one click away when OctoPrint would not send the job's mix commands.
 *
 * When a print of such a file starts anyway, the plugin pauses it before the first
 * lost command and says so with a plugin message; this view model then shows a
 * dialog with the fixes (a fix resumes the print) and OctoPrint's cancel.
 */
$(function () {
    var UI = window.ImpressionUI;

    function ImpressionStateViewModel(parameters) {
        var self = this;

        self.printerState = parameters[0];
        self.settingsViewModel = parameters[1];
        self.loginState = parameters[2];
        self.access = parameters[3];

        var can = function (name) {
            self.loginState.currentUser(); // re-evaluate on login changes
            var permission = self.access.permissions && self.access.permissions[name];
            return permission !== undefined && self.loginState.hasPermission(permission);
        };
        self.canFix = ko.pureComputed(function () {
            return can("SETTINGS");
        });

        self.analysis = ko.observable(undefined);

        self._selectedPath = function () {
            if (self.printerState.sd()) return undefined;
            var path = self.printerState.filepath();
            return path && /\.(gcode|gco|g)$/i.test(path) ? path : undefined;
        };

        self.delivery = new UI.DeliveryCheck(function () {
            var path = self._selectedPath();
            return path && self.analysis() ? {file: path} : null;
        }, self.canFix);

        self._inletColor = function (name) {
            var s = self.settingsViewModel.settings;
            var p = s && s.plugins && s.plugins.impression;
            var inlets = p ? ko.mapping.toJS(p.palette.inlets) : [];
            var inlet = _.find(inlets, function (i) {
                return i.name === name;
            });
            return (inlet && UI.hexOf(inlet.color)) || "#cccccc";
        };

        self.inlets = ko.pureComputed(function () {
            var a = self.analysis();
            return _.map((a && a.inlets) || [], function (inlet) {
                return {
                    label: _.sprintf(gettext("Filament (%(name)s)"), {name: inlet.name}),
                    title: _.sprintf(gettext("Filament from the inlet %(name)s"), {
                        name: inlet.name
                    }),
                    value: formatFilament({length: inlet.length, volume: inlet.volume}),
                    rgb: self._inletColor(inlet.name)
                };
            });
        });
        self.visible = ko.pureComputed(function () {
            return self.inlets().length > 0 || self.delivery.problem();
        });

        self._request = 0;
        self.refresh = function () {
            var path = self._selectedPath();
            var request = ++self._request;
            if (!path || !self.loginState.isUser()) {
                self.analysis(undefined);
                self.delivery.refresh();
                return;
            }
            OctoPrint.files
                .get("local", path)
                .done(function (entry) {
                    if (request !== self._request) return;
                    var analysis = entry && entry.gcodeAnalysis;
                    // only Impression jobs carry the per-inlet figures
                    self.analysis((analysis && analysis.impression) || undefined);
                    self.delivery.refresh();
                })
                .fail(function () {
                    if (request !== self._request) return;
                    self.analysis(undefined);
                    self.delivery.refresh();
                });
        };
        self.printerState.filepath.subscribe(function () {
            self.refresh();
        });

        // ------------------------------------------------------------ a paused print

        self.pausedFile = ko.observable("");
        self.pausedDelivery = new UI.DeliveryCheck(function () {
            return self.pausedFile() ? {file: self.pausedFile()} : null;
        }, self.canFix);

        self.cancelPrint = function () {
            OctoPrint.job.cancel().always(function () {
                $("#impression_delivery_modal").modal("hide");
            });
        };

        self.onDataUpdaterPluginMessage = function (plugin, data) {
            if (plugin !== "impression" || !data || !data.payload) return;
            if (data.type === "delivery_problem") {
                var payload = data.payload;
                if (payload.when === "print_paused") {
                    self.pausedFile(payload.file || "");
                    self.pausedDelivery.paused(!!payload.paused);
                    self.pausedDelivery.result(payload.delivery);
                    $("#impression_delivery_modal").modal("show");
                } else if (payload.file === self._selectedPath()) {
                    self.delivery.result(payload.delivery);
                }
            } else if (data.type === "delivery_fixed") {
                if (self.pausedDelivery.result() && data.payload.delivery) {
                    var fixed = data.payload.delivery.ok;
                    if (fixed) $("#impression_delivery_modal").modal("hide");
                }
                self.refresh();
            }
        };

        self.pausedDelivery.result.subscribe(function (result) {
            // a fix applied from the dialog resumes the print: nothing left to show
            if (result && result.ok) $("#impression_delivery_modal").modal("hide");
        });

        self.onEventPrinterProfileModified = self.refresh;
        self.onEventConnected = self.refresh;
        self.onEventSettingsUpdated = self.refresh;
        self.onUserLoggedIn = self.refresh;
        self.onAllBound = self.refresh;

        // The lines go below OctoPrint's "Filament (Tool 0)", above the print time.
        var slot = $("#impression_state_slot");
        var anchor = $("#state [data-bind*='estimatedPrintTimeString']").first().prev("span");
        if (slot.length && anchor.length) slot.insertBefore(anchor);
    }

    OCTOPRINT_VIEWMODELS.push({
        construct: ImpressionStateViewModel,
        name: "impressionStateViewModel",
        dependencies: [
            "printerStateViewModel",
            "settingsViewModel",
            "loginStateViewModel",
            "accessViewModel"
        ],
        elements: ["#impression_state", "#impression_delivery_modal"]
    });
});
