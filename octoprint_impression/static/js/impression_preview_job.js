/*
 * Impression preview tab: the preview job in the plugin's worker, a part the
 * tab's view model drives (impression_preview.js). It starts the job, follows it
 * (the plugin messages "preview_part" and "preview_done", and polling for
 * progress) and hands each part of the result on as soon as it is ready.
 *
 * Loaded after impression_common.js and before impression_preview.js (see get_assets).
 */
(function (UI) {
    var POLL_MS = 700;

    /**
     * One preview job at a time: its id, progress, stage and error.
     *
     * @param {Object} handlers have(): the names of the parts shown already;
     *     onParts(parts): parts that arrived ({name: {key: value}});
     *     onResult(result): the finished preview's whole result
     */
    UI.PreviewJob = function (handlers) {
        var self = this;

        self.jobId = ko.observable(undefined);
        self.running = ko.observable(false);
        self.progress = ko.observable(0);
        self.error = ko.observable(undefined);
        self.resultPath = ko.observable(undefined);
        self._pollTimer = undefined;

        self.stage = ko.observable(undefined);
        // The part of the preview being computed, named as its panel is.
        self.stageNames = {
            plan: gettext("Colour plan"),
            toolpath: gettext("Toolpaths"),
            stats: gettext("G-code file"),
            intents: gettext("Rendering intent"),
            predicted: gettext("Predicted print")
        };
        self.stageText = ko.pureComputed(function () {
            return self.stageNames[self.stage()] || "";
        });
        self.progressText = ko.pureComputed(function () {
            return _.sprintf(gettext("Computing the preview … %(percent)d %%"), {
                percent: Math.round(self.progress() * 100)
            });
        });
        self.previewButtonText = ko.pureComputed(function () {
            return self.running() ? gettext("Cancel") : gettext("Preview");
        });
        self.progressWidth = ko.pureComputed(function () {
            return Math.round(self.progress() * 100) + "%";
        });

        self._started = undefined; // the path and overrides of the preview started last

        /** Whether the preview of ``path`` with these overrides is running. */
        self.runs = function (path, overrides) {
            return (
                self.running() &&
                self._cancelOnStart !== self._started && // not once its cancel is asked for
                _.isEqual(self._started, {path: path, overrides: overrides})
            );
        };

        /** Start a preview of ``path`` with these overrides (dotted setting names). */
        self.start = function (path, overrides) {
            // a preview still running is not wanted any more: it would hold the worker
            if (self.running()) self.cancelPreview();
            var started = (self._started = {path: path, overrides: overrides});
            self._cancelOnStart = undefined;
            self._stopPolling();
            self.error(undefined);
            self.running(true);
            self.progress(0);
            self.stage("plan");
            self.jobId(undefined);
            OctoPrint.plugins.impression
                // the other intent's colour plan comes along for comparison
                .preview(path, overrides, {compare_intents: true})
                .done(function (data) {
                    if (started === self._started) {
                        if (self._cancelOnStart === started && data && data.job) {
                            if (data.status !== "done") {
                                OctoPrint.plugins.impression.cancelPreview(data.job);
                            }
                        }
                        self._onJobState(data, path);
                    } else if (data && data.job && data.status !== "done") {
                        OctoPrint.plugins.impression.cancelPreview(data.job); // replaced
                    }
                })
                .fail(function (xhr) {
                    if (started !== self._started) return;
                    self.running(false);
                    self.error(UI.errorText(xhr));
                });
        };

        self.cancelPreview = function () {
            var job = self.jobId();
            if (job) {
                OctoPrint.plugins.impression.cancelPreview(job);
            } else if (self.running()) {
                // asked before the server answered with the job: cancelled once it does
                self._cancelOnStart = self._started;
            }
        };

        self._onJobState = function (data, path) {
            if (!data) return;
            self.jobId(data.job);
            if (data.progress !== undefined && data.progress !== null) {
                self.progress(data.progress);
            }
            if (data.stage) self.stage(data.stage);
            if (data.parts && !_.isEmpty(data.parts)) handlers.onParts(data.parts);
            if (data.status === "done") {
                self._stopPolling();
                self.running(false);
                self.resultPath(path || self.resultPath());
                handlers.onResult(data.result);
            } else if (data.status === "failed" || data.status === "cancelled") {
                self._stopPolling();
                self.running(false);
                self.error(
                    data.status === "cancelled"
                        ? gettext("The preview was cancelled.")
                        : data.error || gettext("The preview failed.")
                );
            } else {
                self.resultPath(path || self.resultPath());
                self._schedulePoll();
            }
        };

        self._schedulePoll = function () {
            if (self._pollTimer) return;
            self._pollTimer = setTimeout(function () {
                self._pollTimer = undefined;
                self._poll();
            }, POLL_MS);
        };

        self._stopPolling = function () {
            if (self._pollTimer) clearTimeout(self._pollTimer);
            self._pollTimer = undefined;
        };

        self._poll = function () {
            var job = self.jobId();
            if (!job || !self.running()) return;
            OctoPrint.plugins.impression
                .previewStatus(job, handlers.have())
                .done(function (data) {
                    if (data.job === self.jobId()) self._onJobState(data);
                })
                .fail(function (xhr) {
                    self.running(false);
                    self.error(UI.errorText(xhr));
                });
        };

        /** A plugin message: a part of this job is ready, or the job ended. */
        self.onPluginMessage = function (data) {
            var ours = data.payload && data.payload.job === self.jobId();
            if ((data.type === "preview_part" || data.type === "preview_done") && ours) {
                self._stopPolling();
                self._poll();
            }
        };
    };
})(window.ImpressionUI);
