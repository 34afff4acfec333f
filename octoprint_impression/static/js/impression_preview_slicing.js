/*
 * Impression preview tab: slicing the previewed job into a G-code file (and
 * printing it), with the check that every mix reaches the printer; a part the
 * tab's view model drives (impression_preview.js). It follows OctoPrint's
 * slicing events for the file it started.
 *
 * Loaded after impression_common.js and before impression_preview.js (see get_assets).
 */
(function (UI) {
    /**
     * The tab's slicing controls.
     *
     * @param {Object} vm the tab's view model: selectedPath, overrides, printerState,
     *     loginState, canSlice and can(permission name)
     */
    UI.PreviewSlicing = function (vm) {
        var self = this;

        self.gcodeName = ko.observable("");
        self.slicing = ko.observable(false);
        self.sliceProgress = ko.observable(0);
        self.sliceTarget = ko.observable(undefined);
        self.sliceMessage = ko.observable(undefined);
        self.sliceError = ko.observable(undefined);

        vm.selectedPath.subscribe(function (path) {
            self.gcodeName(path ? UI.stripExtension(path) + ".gcode" : "");
        });

        self.printRunning = ko.pureComputed(function () {
            return !!(vm.printerState.isPrinting() || vm.printerState.isPaused());
        });
        // OctoPrint refuses (409) slicing into the file it is printing
        self._targetIsPrinting = ko.pureComputed(function () {
            if (!self.printRunning() || vm.printerState.sd()) return false;
            var target = self._gcodeTarget();
            var path = target.folder ? target.folder + "/" + target.name : target.name;
            return vm.printerState.filepath() === path;
        });

        // Slicing while printing works: the slicer declares "same_device": False (it runs
        // niced in a child process, slicer.py), so OctoPrint's API accepts it during a print.
        self.enableSlice = ko.pureComputed(function () {
            return (
                vm.canSlice() &&
                !!vm.selectedPath() &&
                !self.slicing() &&
                !!String(self.gcodeName() || "").trim() &&
                !self._targetIsPrinting()
            );
        });
        self.enableSliceAndPrint = ko.pureComputed(function () {
            return self.enableSlice() && !!vm.printerState.isReady();
        });
        self.sliceTitle = ko.pureComputed(function () {
            if (self._targetIsPrinting()) {
                return gettext(
                    "This file is being printed: give the G-code file another name to slice now."
                );
            }
            if (self.printRunning()) {
                return gettext(
                    "Slicing runs beside the print; the G-code file appears in the file list."
                );
            }
            return "";
        });
        self.sliceAndPrintTitle = ko.pureComputed(function () {
            if (self.printRunning()) {
                // OctoPrint has no print queue: it starts a sliced file only on an idle printer
                return gettext(
                    "A print is running: Slice now, then print the file from the file list once the printer is idle."
                );
            }
            if (!vm.printerState.isOperational()) {
                return gettext("Connect the printer to print right after slicing.");
            }
            if (!vm.printerState.isReady()) {
                return gettext("The printer is busy: print right after slicing once it is ready.");
            }
            return gettext("Slice, then start printing the G-code file.");
        });

        // Would the printer get every mix of the next slice? (the selected printer profile
        // and serial settings against the job's tool commands; fixes one click away)
        self.canFixDelivery = ko.pureComputed(function () {
            vm.loginState.currentUser();
            return vm.can("SETTINGS");
        });
        self.delivery = new UI.DeliveryCheck(function () {
            return vm.canSlice() && vm.selectedPath() ? {} : null;
        }, self.canFixDelivery);
        self._refreshDelivery = _.debounce(function () {
            self.delivery.refresh();
        }, 100);
        vm.selectedPath.subscribe(self._refreshDelivery);
        self.onEventPrinterProfileModified = self._refreshDelivery;
        self.onEventConnected = self._refreshDelivery;

        self.sliceProgressWidth = ko.pureComputed(function () {
            return Math.round(self.sliceProgress()) + "%";
        });
        self.sliceProgressText = ko.pureComputed(function () {
            return _.sprintf(gettext("Slicing … %(percent)d %%"), {
                percent: Math.round(self.sliceProgress())
            });
        });

        self._gcodeTarget = function () {
            var name = String(self.gcodeName() || "").trim();
            if (!/\.(gcode|gco|g)$/i.test(name)) name += ".gcode";
            var path = vm.selectedPath() || "";
            var slash = path.lastIndexOf("/");
            var folder = slash >= 0 ? path.substr(0, slash) : "";
            // a folder typed with the name ("sub/name") goes below the picture's folder
            var typed = name.lastIndexOf("/");
            if (typed >= 0) {
                var sub = _.compact(name.substr(0, typed).split("/")).join("/");
                folder = folder && sub ? folder + "/" + sub : folder || sub;
                name = name.substr(typed + 1);
            }
            return {name: name, folder: folder};
        };

        // The ends of slices into other names that arrive while the slice request is under
        // way: OctoPrint may store the file under a sanitised name and report its end (a
        // slice answered from its preview takes a moment) before its answer gives that name.
        var endedMeanwhile = null;

        self.slice = function (andPrint) {
            if (!self.enableSlice()) return;
            // this request's own: a late answer to an earlier one must not take it
            var pending = (endedMeanwhile = {});
            var target = self._gcodeTarget();
            self.sliceError(undefined);
            self.sliceMessage(undefined);
            self.sliceProgress(0);
            self.slicing(true);
            self.sliceTarget(
                target.folder ? target.folder + "/" + target.name : target.name
            );
            OctoPrint.plugins.impression
                .slice(vm.selectedPath(), vm.overrides(), {
                    gcode: target.name,
                    path: target.folder || undefined,
                    print: andPrint === true
                })
                .done(function (body) {
                    if (endedMeanwhile !== pending) return; // another slice started since
                    endedMeanwhile = null;
                    // OctoPrint may store it under a sanitised name ("a?.gcode" as "a.gcode"),
                    // which its slicing events then carry
                    if (!body || !body.path || !self.slicing()) return;
                    self.sliceTarget(body.path);
                    if (pending[body.path]) pending[body.path]();
                })
                .fail(function (xhr) {
                    if (endedMeanwhile !== pending) return;
                    endedMeanwhile = null;
                    self.slicing(false);
                    self.sliceError(UI.errorText(xhr));
                });
        };
        self.sliceOnly = function () {
            self.slice(false);
        };
        self.sliceAndPrint = function () {
            self.slice(true);
        };
        self.cancelSlice = function () {
            var target = self.sliceTarget();
            if (target) OctoPrint.plugins.impression.cancelSlice(target);
        };

        var isOurSlice = function (payload) {
            var target = self.sliceTarget();
            return self.slicing() && target && payload && payload.gcode === target;
        };
        self.onSlicingProgress = function (slicer, modelPath, machinecodePath, progress) {
            if (slicer !== "impression" || !self.slicing()) return;
            if (machinecodePath === self.sliceTarget()) self.sliceProgress(progress);
        };
        // An end event's handler: applied when it is our slice's, kept for the answer while
        // the slice request is under way.
        var onEnd = function (handle) {
            return function (payload) {
                if (isOurSlice(payload)) {
                    handle(payload);
                } else if (endedMeanwhile && payload && payload.gcode) {
                    endedMeanwhile[payload.gcode] = function () {
                        handle(payload);
                    };
                }
            };
        };
        self.onEventSlicingDone = onEnd(function (payload) {
            self.slicing(false);
            self.sliceProgress(100);
            self.sliceMessage(
                _.sprintf(gettext("%(name)s is ready in the file list."), {
                    name: payload.gcode
                })
            );
        });
        self.onEventSlicingFailed = onEnd(function (payload) {
            self.slicing(false);
            self.sliceError(payload.reason || gettext("Slicing failed."));
        });
        self.onEventSlicingCancelled = onEnd(function () {
            self.slicing(false);
            self.sliceError(gettext("Slicing was cancelled."));
        });
    };
})(window.ImpressionUI);
