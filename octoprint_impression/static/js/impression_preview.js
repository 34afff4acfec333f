/*
 * Impression preview tab: pick or drop an image, set the job's size, colours,
 * strategy and palette mode, and see the original, the colour plan and the
 * toolpaths side by side, with the job's figures; then slice (and print).
 *
 * The heavy work runs in the plugin's worker process.  This view model holds
 * the tab's choices (image, size, colours, strategy) and drives its parts, each
 * in a file of its own (loaded before this one, see get_assets): the preview job
 * and its progress (impression_preview_job.js), the result with the toolpath
 * canvas (impression_preview_result.js), slicing (impression_preview_slicing.js)
 * and upload and drop (impression_preview_upload.js).  The preview is
 * progressive: each part of the result (the colour plan, the toolpaths, the
 * figures, the predicted print) shows as soon as it is ready.
 */
$(function () {
    var UI = window.ImpressionUI;
    // While the tab is open the worker is kept warm (well inside its 300 s release).
    var KEEP_WARM_MS = 60000;

    function ImpressionPreviewViewModel(parameters) {
        var self = this;

        self.loginState = parameters[0];
        self.access = parameters[1];
        self.settingsViewModel = parameters[2];
        self.files = parameters[3];
        self.printerState = parameters[4];

        // ------------------------------------------------------------ permissions

        var can = function (name) {
            var permissions = self.access.permissions;
            var permission = permissions && permissions[name];
            return permission !== undefined && self.loginState.hasPermission(permission);
        };
        self.canPreview = ko.pureComputed(function () {
            self.loginState.currentUser(); // re-evaluate on login changes
            return can("PLUGIN_IMPRESSION_PREVIEW");
        });
        self.canSlice = ko.pureComputed(function () {
            self.loginState.currentUser();
            return can("SLICE");
        });
        self.canUpload = ko.pureComputed(function () {
            self.loginState.currentUser();
            return can("FILES_UPLOAD");
        });

        // ------------------------------------------------------------ images

        self.images = ko.observableArray([]);
        self.selectedPath = ko.observable(undefined);

        self.requestImages = function () {
            if (!self.loginState.isUser()) return $.Deferred().resolve().promise();
            return OctoPrint.files.listForLocation("local", true).done(function (data) {
                var found = [];
                var walk = function (entries) {
                    _.each(entries || [], function (entry) {
                        if (entry.type === "folder") {
                            walk(entry.children);
                        } else if (entry.type === "image" || UI.isImagePath(entry.path)) {
                            found.push({
                                path: entry.path,
                                display: entry.display || entry.name,
                                date: entry.date
                            });
                        }
                    });
                };
                walk(data.files);
                found.sort(function (a, b) {
                    return (b.date || 0) - (a.date || 0);
                });
                self.images(found);
                if (self.selectedPath() && !_.find(found, {path: self.selectedPath()})) {
                    self.selectedPath(undefined);
                }
            });
        };

        // ------------------------------------------------------------ job settings

        self.widthMm = ko.observable("");
        self.k = ko.observable(6);
        self.strategy = ko.observable("contour");
        self.paletteMode = ko.observable("nearest");
        self.intent = ko.observable("perceptual");
        self.strategies = [
            {id: "contour", name: gettext("Contours")},
            {id: "walk", name: gettext("Walk")}
        ];
        self.paletteModes = [
            {id: "nearest", name: gettext("Nearest mixes")},
            {id: "distinct", name: gettext("Distinct mixes")},
            {id: "auto", name: gettext("Automatic")}
        ];
        self.intents = [
            {id: "perceptual", name: gettext("Perceptual")},
            {id: "colorimetric", name: gettext("Colorimetric")}
        ];
        self.intentName = function (id) {
            var found = _.findWhere(self.intents, {id: id});
            return found ? found.name : id;
        };

        // The defaults last loaded: a choice the user changed since keeps the change.
        self._jobDefaults = undefined;
        self._loadJobDefaults = function () {
            var s = self.settingsViewModel.settings;
            var p = s && s.plugins && s.plugins.impression;
            if (!p) return;
            var width = p.placement.width_mm();
            var defaults = {
                widthMm: width === null || width === undefined ? "" : width,
                k: p.image.k(),
                strategy: p.toolpath.strategy(),
                paletteMode: p.image.palette_mode(),
                intent: p.image.intent()
            };
            var before = self._jobDefaults;
            _.each(defaults, function (value, name) {
                if (!before || String(self[name]()) === String(before[name])) self[name](value);
            });
            self._jobDefaults = defaults;
        };

        /** The job's choices as dotted overrides (numbers as numbers). */
        self.overrides = function () {
            var o = {
                "image.k": parseInt(self.k(), 10),
                "toolpath.strategy": self.strategy(),
                "image.palette_mode": self.paletteMode(),
                "image.intent": self.intent()
            };
            var width = String(self.widthMm() === null ? "" : self.widthMm()).trim();
            if (width !== "") {
                o["placement.width_mm"] = Number(width.replace(",", "."));
                o["placement.height_mm"] = null;
            }
            return o;
        };

        self.can = can;

        // ------------------------------------------------------------ the parts it drives

        self._tabElement = function () {
            return document.getElementById("tab_plugin_impression");
        };
        self._tabActive = function () {
            var tab = self._tabElement();
            return !!tab && $(tab).is(":visible");
        };

        // The preview job (impression_preview_job.js), its result on show with the
        // toolpath canvas (impression_preview_result.js), slicing
        // (impression_preview_slicing.js) and upload and drop
        // (impression_preview_upload.js).
        self.job = new UI.PreviewJob({
            have: function () {
                return _.keys(self.view._parts || {});
            },
            onParts: function (parts) {
                self.view._showParts(parts);
            },
            onResult: function (result) {
                self.view._showResult(result);
            }
        });
        self.view = new UI.PreviewResult(self.intents, self.intentName, self.job.resultPath);
        self.slicer = new UI.PreviewSlicing(self);
        self.uploads = new UI.PreviewUpload(self);
        // The tab's template binds the parts' public members on this view model, and
        // other view models read them here (result(), stats(), toolpath()); OctoPrint
        // calls their event handlers (onEventSlicingDone, …) on it.
        _.each([self.job, self.view, self.slicer, self.uploads], function (part) {
            _.each(part, function (member, name) {
                if (name.charAt(0) !== "_") self[name] = member;
            });
        });

        // ------------------------------------------------------------ preview job

        self.enablePreview = ko.pureComputed(function () {
            return self.canPreview() && (!!self.selectedPath() || self.running());
        });

        /** The Preview button: start a preview, or cancel the one running. */
        self.previewOrCancel = function () {
            if (self.running()) self.cancelPreview();
            else self.preview();
        };

        self.preview = function () {
            var path = self.selectedPath();
            if (!path || !self.canPreview()) return;
            var overrides = self.overrides();
            if (self.job.runs(path, overrides)) return; // pressed again: it is on its way
            self.view.clear();
            self.job.start(path, overrides);
        };

        /** Preview (and then slice) with the intent of a compared plan. */
        self.useIntent = function (plan) {
            if (!plan || plan.chosen || self.running()) return;
            self.intent(plan.intent);
            self.preview();
        };

        self.onDataUpdaterPluginMessage = function (plugin, data) {
            if (plugin !== "impression" || !data) return;
            if (data.type === "delivery_fixed") self.slicer._refreshDelivery();
            self.job.onPluginMessage(data);
        };


        // ------------------------------------------------------------ OctoPrint callbacks

        self.onStartup = function () {
            self.uploads._installDropHandlers();
            $(window).on(
                "resize",
                _.debounce(function () {
                    self.redraw();
                }, 150)
            );
        };

        self.onUserLoggedIn = function () {
            self.requestImages();
        };

        self.onEventSettingsUpdated = function () {
            // the new values arrive later, when the settings view model has fetched them
            // (see _ensureJobDefaults); only the delivery check is asked again now
            self.slicer._refreshDelivery();
        };

        self.onEventUpdatedFiles = function (payload) {
            if (!payload || payload.type === "printables") self.requestImages();
        };

        self._defaultsLoaded = false;
        self._ensureJobDefaults = function () {
            if (self._defaultsLoaded) return;
            var s = self.settingsViewModel.settings;
            if (!(s && s.plugins && s.plugins.impression)) return;
            self._defaultsLoaded = true;
            self._loadJobDefaults();
            // OctoPrint updates these observables in place when it fetches stored settings:
            // a default changed elsewhere reaches a choice the user left at the default
            var p = s.plugins.impression;
            _.each(
                [p.placement.width_mm, p.image.k, p.toolpath.strategy, p.image.palette_mode, p.image.intent],
                function (observable) {
                    observable.subscribe(function () {
                        if (!self.result()) self._loadJobDefaults();
                    });
                }
            );
        };

        self._keepWarmTimer = undefined;
        self._keepWarm = function () {
            if (!self.canPreview() || !self._tabActive()) {
                if (self._keepWarmTimer) clearInterval(self._keepWarmTimer);
                self._keepWarmTimer = undefined;
                return;
            }
            OctoPrint.plugins.impression.keepWarm();
            if (!self._keepWarmTimer) {
                self._keepWarmTimer = setInterval(self._keepWarm, KEEP_WARM_MS);
            }
        };

        self.onAfterTabChange = function (current) {
            if (current !== "#tab_plugin_impression") return;
            self._keepWarm();
            self._ensureJobDefaults();
            self.requestImages();
            self.redraw();
            self.slicer._refreshDelivery();
        };

        /** Show the tab with ``entry`` (a file list entry or a path) and preview it. */
        UI.openPreview = function (entry) {
            var path = entry && entry.path ? entry.path : entry;
            self._ensureJobDefaults();
            var link = $('#tabs a[href="#tab_plugin_impression"]');
            if (link.length) link.tab("show");
            self.requestImages().always(function () {
                self.selectedPath(path);
                if (self.selectedPath() === path) self.preview();
            });
        };

        self.onAllBound = function () {
            if (self.loginState.isUser()) self.requestImages();
            if (self._tabActive()) self.onAfterTabChange("#tab_plugin_impression");
        };
    }

    OCTOPRINT_VIEWMODELS.push({
        construct: ImpressionPreviewViewModel,
        name: "impressionPreviewViewModel",
        dependencies: [
            "loginStateViewModel",
            "accessViewModel",
            "settingsViewModel",
            "filesViewModel",
            "printerStateViewModel"
        ],
        elements: ["#tab_plugin_impression"]
    });
});
