/*
 * Impression preview tab: an image uploaded from the file chooser or dropped on
 * the open tab, then previewed; a part the tab's view model drives
 * (impression_preview.js).
 *
 * Loaded after impression_common.js and before impression_preview.js (see get_assets).
 */
(function (UI) {
    /**
     * Upload and drop of images onto the tab.
     *
     * @param {Object} vm the tab's view model: canUpload, files, requestImages,
     *     selectedPath, preview, _tabActive and _tabElement
     */
    UI.PreviewUpload = function (vm) {
        var self = this;

        self.uploading = ko.observable(false);
        self.dropHover = ko.observable(false);

        self.uploadFile = function (file) {
            if (!file || !vm.canUpload()) return;
            if (!UI.isImagePath(file.name)) {
                UI.notifyError(
                    gettext("Not an image"),
                    _.sprintf(
                        gettext(
                            "%(name)s is not one of the image types Impression reads (%(types)s)."
                        ),
                        {
                            name: file.name,
                            types: UI.IMAGE_EXTENSIONS.join(", ")
                        }
                    )
                );
                return;
            }
            self.uploading(true);
            OctoPrint.files
                .upload("local", file)
                .done(function (response) {
                    var data = _.isArray(response) ? response[0] : response;
                    var path = UI.uploadedLocalPath(data);
                    vm.requestImages().always(function () {
                        if (path) {
                            vm.selectedPath(path);
                            vm.preview();
                        }
                    });
                })
                .fail(function (response) {
                    var xhr = _.isArray(response) ? response[0] : response;
                    UI.notifyError(gettext("Upload failed"), UI.errorText(xhr));
                })
                .always(function () {
                    self.uploading(false);
                });
        };

        self.onFileChosen = function (data, event) {
            var input = event.target;
            if (input.files && input.files.length) self.uploadFile(input.files[0]);
            input.value = "";
        };

        self._dragHasFiles = function (e) {
            var types = e.dataTransfer && e.dataTransfer.types;
            return !!types && _.contains(_.toArray(types), "Files");
        };
        self._pointInTab = function (e) {
            var rect = vm._tabElement().getBoundingClientRect();
            return (
                e.clientX >= rect.left &&
                e.clientX <= rect.right &&
                e.clientY >= rect.top &&
                e.clientY <= rect.bottom
            );
        };

        // Files dragged over the open tab are ours: OctoPrint's document-wide
        // drag handler (the upload overlay of the file list) is kept out of it
        // by stopping these events in the capture phase.
        self._installDropHandlers = function () {
            var over = function (e) {
                if (!vm._tabActive() || !self._dragHasFiles(e) || !vm.canUpload())
                    return;
                if (!self._pointInTab(e)) {
                    self.dropHover(false);
                    return;
                }
                e.preventDefault();
                e.stopPropagation();
                e.dataTransfer.dropEffect = "copy";
                // A drag that entered the page elsewhere has shown the file list's
                // upload overlay; OctoPrint offers no public way to close it, so its
                // private closer is called when present (nothing is wrapped).
                if (vm.files._forceEndDragNDrop) vm.files._forceEndDragNDrop();
                self.dropHover(true);
            };
            window.addEventListener("dragenter", over, true);
            window.addEventListener("dragover", over, true);
            window.addEventListener(
                "dragleave",
                function (e) {
                    if (!e.relatedTarget) self.dropHover(false);
                },
                true
            );
            window.addEventListener(
                "drop",
                function (e) {
                    if (!vm._tabActive() || !self._dragHasFiles(e) || !vm.canUpload())
                        return;
                    self.dropHover(false);
                    if (!self._pointInTab(e)) return;
                    e.preventDefault();
                    e.stopPropagation();
                    var files = e.dataTransfer.files;
                    if (files && files.length) self.uploadFile(files[0]);
                },
                true
            );
        };
    };
})(window.ImpressionUI);
