/*
 * Impression: helpers shared by the settings and preview view models.
 *
 * Loaded before the view models (see get_assets); everything lives on
 * window.ImpressionUI so the bundled, concatenated JS of OctoPrint gets a
 * single global from this plugin.
 */
(function (global) {
    var UI = {};

    /** Extensions of the "image" file type (the server's extension tree decides). */
    UI.IMAGE_EXTENSIONS = ["png", "jpg", "jpeg", "bmp", "webp", "tif", "tiff", "gif"];

    UI.isImagePath = function (path) {
        if (!path) return false;
        var lower = String(path).toLowerCase();
        return _.some(UI.IMAGE_EXTENSIONS, function (ext) {
            return _.endsWith(lower, "." + ext);
        });
    };

    /**
     * The local-storage path of the file an upload answer names, or undefined: OctoPrint
     * 2.0 answers {file: {origin, path}}, 1.11 {files: {local: {path}}}.
     */
    UI.uploadedLocalPath = function (response) {
        if (!response) return undefined;
        if (response.file) {
            return response.file.origin === "local" ? response.file.path : undefined;
        }
        return response.files && response.files.local ? response.files.local.path : undefined;
    };

    UI.stripExtension = function (name) {
        var slash = name.lastIndexOf("/");
        var base = slash >= 0 ? name.substr(slash + 1) : name;
        var dot = base.lastIndexOf(".");
        return dot > 0 ? base.substr(0, dot) : base;
    };

    /** The colour grammar of core.config.parse_color: sRGB hex or CIELAB. */
    var HEX_RE = /^#?([0-9a-fA-F]{6})$/;
    var LAB_RE =
        /^\s*(?:lab\s*\(\s*)?(-?\d+(?:\.\d+)?)\s*[, ]\s*(-?\d+(?:\.\d+)?)\s*[, ]\s*(-?\d+(?:\.\d+)?)\s*\)?\s*$/i;

    /** null if ``text`` is a valid colour, else a (translated) reason. */
    UI.colorError = function (text) {
        text = (text || "").trim();
        if (!text) return null;
        if (HEX_RE.test(text)) return null;
        var m = LAB_RE.exec(text);
        if (m) {
            var L = parseFloat(m[1]);
            if (L < 0 || L > 100) {
                return gettext("CIELAB lightness must be within 0 to 100");
            }
            return null;
        }
        return gettext("Enter #rrggbb or CIELAB as L, a, b");
    };

    /** "#rrggbb" for a hex colour text, else undefined (CIELAB needs the server). */
    UI.hexOf = function (text) {
        var m = HEX_RE.exec((text || "").trim());
        return m ? "#" + m[1].toLowerCase() : undefined;
    };

    UI.today = function () {
        var d = new Date();
        var pad = function (n) {
            return n < 10 ? "0" + n : "" + n;
        };
        return d.getFullYear() + "-" + pad(d.getMonth() + 1) + "-" + pad(d.getDate());
    };

    // ------------------------------------------------------------------ formatting

    /**
     * The language of OctoPrint's UI (its global LOCALE: the user's choice, else the
     * browser's), so numbers read like the words around them: "50,000,000" in
     * English, "50.000.000" and "0,4" in German.
     */
    UI.locale = function () {
        var locale = global.LOCALE;
        if (!locale || locale === "_default") return undefined; // the browser's
        return String(locale).replace("_", "-");
    };

    UI.formatNumber = function (value, digits) {
        if (value === undefined || value === null || value === "" || isNaN(value))
            return "–";
        var options = {
            maximumFractionDigits: digits === undefined ? 0 : digits,
            minimumFractionDigits: 0
        };
        try {
            return Number(value).toLocaleString(UI.locale(), options);
        } catch (e) {
            return Number(value).toLocaleString(undefined, options); // unknown locale tag
        }
    };

    UI.formatDuration = function (seconds) {
        if (seconds === undefined || seconds === null || isNaN(seconds)) return "–";
        seconds = Math.round(seconds);
        var h = Math.floor(seconds / 3600);
        var m = Math.floor((seconds % 3600) / 60);
        var s = seconds % 60;
        if (h > 0) {
            return _.sprintf(gettext("%(h)d h %(m)02d min"), {h: h, m: m});
        }
        return _.sprintf(gettext("%(m)d min %(s)02d s"), {m: m, s: s});
    };

    UI.formatLength = function (mm) {
        if (mm === undefined || mm === null || isNaN(mm)) return "–";
        if (Math.abs(mm) >= 1000) {
            return _.sprintf(gettext("%(value)s m"), {
                value: UI.formatNumber(mm / 1000, 2)
            });
        }
        return _.sprintf(gettext("%(value)s mm"), {value: UI.formatNumber(mm, 0)});
    };

    /** Message of a failed OctoPrint/jQuery request (the API's error body). */
    UI.errorText = function (xhr) {
        if (!xhr) return gettext("Unknown error");
        var json = xhr.responseJSON;
        if (!json && xhr.responseText) {
            try {
                json = JSON.parse(xhr.responseText);
            } catch (e) {
                json = undefined;
            }
        }
        if (json && (json.error || json.message)) return json.error || json.message;
        if (xhr.responseText && xhr.responseText.length < 500) {
            // Flask's HTML error pages: keep the description paragraph
            var text = $("<div>").html(xhr.responseText).find("p").text();
            if (text) return text;
        }
        return xhr.statusText || gettext("Unknown error");
    };

    UI.notifyError = function (title, text) {
        new PNotify({
            title: title,
            text: _.escape(text),
            type: "error",
            hide: false
        });
    };

    // ------------------------------------------------------------------ mix delivery

    /**
     * The delivery check of one place (slicing dialog, Impression tab, State panel):
     * would OctoPrint drop mix commands of the job, and the fixes one click away.
     *
     * ``source()`` returns the check's options ({file, profile}) or null when there is
     * nothing to check; ``canFix()`` whether the user may apply fixes (SETTINGS).
     * Rendered by the knockout template "impression-delivery-template".
     */
    UI.DeliveryCheck = function (source, canFix) {
        var self = this;
        self.result = ko.observable(undefined);
        self.error = ko.observable(undefined);
        self.fixing = ko.observable(false);
        self.paused = ko.observable(false);
        self._request = 0;

        self.problem = ko.pureComputed(function () {
            var r = self.result();
            return !!r && r.ok === false;
        });
        self.message = ko.pureComputed(function () {
            var r = self.result();
            return (r && r.message) || "";
        });
        self.fixes = ko.pureComputed(function () {
            var r = self.result();
            if (!r || !canFix()) return [];
            return _.map(r.fixes || [], function (fix) {
                return {
                    id: fix.id,
                    label: fix.label,
                    apply: function () {
                        self.apply(fix.id);
                    }
                };
            });
        });
        self.noFixText = ko.pureComputed(function () {
            var r = self.result();
            if (!r || !r.fixes || !r.fixes.length || canFix()) return "";
            return gettext("Ask an administrator to apply one of the fixes in the settings.");
        });

        self.refresh = function () {
            var options = source();
            var request = ++self._request;
            if (!options || !OctoPrint.plugins.impression) {
                self.result(undefined);
                return $.Deferred().resolve().promise();
            }
            return OctoPrint.plugins.impression
                .delivery(options)
                .done(function (data) {
                    if (request !== self._request) return;
                    self.error(undefined);
                    self.result(data);
                })
                .fail(function (xhr) {
                    if (request !== self._request) return;
                    self.result(undefined);
                    // 404: the file is gone or not (yet) there; nothing to warn about
                    if (xhr && xhr.status !== 404) self.error(UI.errorText(xhr));
                });
        };

        self.apply = function (fix) {
            var options = source() || {};
            self.fixing(true);
            return OctoPrint.plugins.impression
                .fixDelivery(fix, {file: options.file, resume: self.paused()})
                .done(function (data) {
                    self.paused(false);
                    self.result(data && data.delivery);
                })
                .fail(function (xhr) {
                    UI.notifyError(gettext("Could not apply the fix"), UI.errorText(xhr));
                })
                .always(function () {
                    self.fixing(false);
                });
        };
    };

    // ------------------------------------------------------------------ toolpath canvas

    /**
     * The sections of a preview layer in print order. A layer that repeats an
     * earlier one's paths has "same_as" (that layer's index) and
     * "section_order" (indices into its sections), see core/toolpath_json.py.
     */
    UI.layerSections = function (toolpath, layer) {
        if (!layer) return [];
        if (layer.same_as === undefined || layer.same_as === null)
            return layer.sections || [];
        var base = _.find(toolpath.layers || [], function (l) {
            return l.index === layer.same_as;
        });
        var sections = (base && base.sections) || [];
        var order = layer.section_order || _.range(sections.length);
        return _.compact(
            _.map(order, function (k) {
                return sections[k];
            })
        );
    };

    /** Call fn(x, y) every ``step`` mm along the polyline ``coords`` (flat x, y array). */
    UI.eachPoint = function (coords, step, fn) {
        if (!coords || coords.length < 2) return;
        fn(coords[0], coords[1]);
        var carry = 0; // distance walked since the last point
        for (var i = 2; i + 1 < coords.length; i += 2) {
            var x0 = coords[i - 2],
                y0 = coords[i - 1];
            var dx = coords[i] - x0,
                dy = coords[i + 1] - y0;
            var length = Math.sqrt(dx * dx + dy * dy);
            var t = step - carry;
            while (t <= length + 1e-9) {
                fn(x0 + (dx * t) / length, y0 + (dy * t) / length);
                t += step;
            }
            carry = length - (t - step);
        }
    };

    /**
     * Draw one layer of a preview toolpath (the JSON of core.toolpath_json) on a canvas.
     *
     * Extruded paths are drawn as round-capped lines of the printed line width
     * in their mix colour, travels dashed, and the excluded points as black
     * cells (the paper's FIG. 4). The canvas is sized to its parent's width
     * and the device pixel ratio, so it stays sharp on phones.
     *
     * @param {HTMLCanvasElement} canvas
     * @param {Object} toolpath  {width_mm, height_mm, line_width_mm, mixes, layers, excluded}
     * @param {Object} options   {layer, hiddenMixes: {index: true}, travels, excluded, points, zoom}
     * @returns {Object} {scale} pixels per mm, for tests and hit testing
     */
    UI.drawToolpath = function (canvas, toolpath, options) {
        options = options || {};
        var parent = canvas.parentElement;
        var cssWidth = Math.max(120, Math.floor(parent ? parent.clientWidth : 300));
        var widthMm = toolpath.width_mm || 1;
        var heightMm = toolpath.height_mm || 1;
        // tall paintings: keep the whole canvas on screen
        var maxHeight = Math.max(240, (global.innerHeight || 800) * 0.75);
        if ((cssWidth * heightMm) / widthMm > maxHeight) {
            cssWidth = Math.floor((maxHeight * widthMm) / heightMm);
        }
        // zoomed in, the panel scrolls; the backing store stays below browser limits
        var zoom = Math.max(1, options.zoom || 1);
        var dpr = global.devicePixelRatio || 1;
        zoom = Math.min(zoom, 12000 / (cssWidth * dpr));
        cssWidth = Math.round(cssWidth * zoom);
        var cssHeight = Math.round((cssWidth * heightMm) / widthMm);

        canvas.style.maxWidth = zoom > 1 ? "none" : "100%";
        canvas.style.width = cssWidth + "px";
        canvas.style.height = cssHeight + "px";
        canvas.width = Math.round(cssWidth * dpr);
        canvas.height = Math.round(cssHeight * dpr);

        var ctx = canvas.getContext("2d");
        var scale = canvas.width / widthMm;
        // Printer coordinates have y up; the canvas has y down.
        var X = function (x) {
            return x * scale;
        };
        var Y = function (y) {
            return canvas.height - y * scale;
        };

        ctx.fillStyle = "#ffffff";
        ctx.fillRect(0, 0, canvas.width, canvas.height);

        var layers = toolpath.layers || [];
        var layer = layers[Math.min(options.layer || 0, Math.max(0, layers.length - 1))];
        var hidden = options.hiddenMixes || {};
        var colors = {};
        _.each(toolpath.mixes || [], function (mix) {
            colors[mix.index] = mix.rgb;
        });

        var lineWidth = Math.max(1, (toolpath.line_width_mm || 0.4) * scale);
        ctx.lineCap = "round";
        ctx.lineJoin = "round";

        var strokePath = function (coords) {
            if (!coords || coords.length < 2) return;
            ctx.beginPath();
            ctx.moveTo(X(coords[0]), Y(coords[1]));
            if (coords.length === 2) {
                // a single extruded point: a dot of the line width
                ctx.lineTo(X(coords[0]) + 0.01, Y(coords[1]));
            }
            for (var i = 2; i + 1 < coords.length; i += 2) {
                ctx.lineTo(X(coords[i]), Y(coords[i + 1]));
            }
            ctx.stroke();
        };

        if (layer) {
            ctx.lineWidth = lineWidth;
            _.each(UI.layerSections(toolpath, layer), function (section) {
                if (hidden[section.mix]) return;
                ctx.strokeStyle = colors[section.mix] || "#888888";
                _.each(section.paths || [], strokePath);
            });

            if (options.points) {
                // every extruded point (one per cell step along a path), as in the paper's FIG. 4
                var step = toolpath.point_pitch_mm || (toolpath.line_width_mm || 0.4) / 2;
                var radius = Math.max(0.75, step * scale * 0.16);
                ctx.fillStyle = "rgba(255, 255, 255, 0.75)";
                // one path for all dots: a single fill is far faster than one per point
                ctx.beginPath();
                _.each(UI.layerSections(toolpath, layer), function (section) {
                    if (hidden[section.mix]) return;
                    _.each(section.paths || [], function (coords) {
                        UI.eachPoint(coords, step, function (x, y) {
                            ctx.moveTo(X(x) + radius, Y(y));
                            ctx.arc(X(x), Y(y), radius, 0, 2 * Math.PI);
                        });
                    });
                });
                ctx.fill();
            }

            if (options.travels !== false) {
                ctx.save();
                ctx.strokeStyle = "rgba(60, 60, 60, 0.55)";
                ctx.lineWidth = Math.max(1, dpr);
                ctx.setLineDash([4 * dpr, 3 * dpr]);
                ctx.lineCap = "butt";
                _.each(layer.travels || [], strokePath);
                ctx.restore();
            }
        }

        if (options.excluded !== false) {
            var excluded = toolpath.excluded || [];
            // a print cell is half a line wide (core.colorplan.model)
            var pitch = toolpath.point_pitch_mm || (toolpath.line_width_mm || 0.4) / 2;
            var cell = Math.max(1.5, pitch * scale);
            ctx.fillStyle = "#000000";
            for (var i = 0; i + 1 < excluded.length; i += 2) {
                ctx.fillRect(
                    X(excluded[i]) - cell / 2,
                    Y(excluded[i + 1]) - cell / 2,
                    cell,
                    cell
                );
            }
        }

        return {scale: scale};
    };

    // ------------------------------------------------------------ calibration

    /** Nothing stored: say which measured-colour rows (``name``, ``inputError()``) are not
     * colours. */
    UI.notifyNotColours = function (rows) {
        var text = _.sprintf(
            ngettext(
                "%(count)d entry is not a colour: %(entries)s. Correct or clear it, then store again.",
                "%(count)d entries are not colours: %(entries)s. Correct or clear them, then store again.",
                rows.length
            ),
            {
                count: rows.length,
                entries: _.map(rows, function (m) {
                    return m.name + " (" + m.inputError() + ")";
                }).join("; ")
            }
        );
        new PNotify({
            title: gettext("Measured colours not stored"),
            text: _.escape(text),
            type: "error"
        });
    };

    /** The refit's outcome (core.calibration's refit report), one sentence. */
    UI.refitText = function (refit) {
        return _.sprintf(
            gettext(
                "Mixing model refitted: mean ΔE00 %(before)s → %(after)s; inlets %(inlets)s."
            ),
            {
                before: UI.formatNumber(refit.mean_before, 2),
                after: UI.formatNumber(refit.mean_after, 2),
                inlets: _.map(refit.inlets, function (i) {
                    return i.name + " " + i.before_hex + " → " + i.after_hex;
                }).join(", ")
            }
        );
    };

    /** What the calibration achieved (core.calibration.report's summary), one paragraph. */
    UI.calibrationText = function (c) {
        if (!c || !c.measured) {
            return gettext(
                "Nothing measured yet: every mix is predicted from the filament colours alone."
            );
        }
        var loo = c.leave_one_out || {};
        var text = _.sprintf(
            ngettext("%(count)d mix measured.", "%(count)d mixes measured.", c.measured),
            {count: c.measured}
        );
        if (loo.count) {
            text +=
                " " +
                _.sprintf(
                    gettext(
                        "Each measured mix predicted from the others: median ΔE00 %(median)s, p95 %(p95)s (the filament colours alone: %(prior)s)."
                    ),
                    {
                        median: UI.formatNumber(loo.median_delta_e00, 2),
                        p95: UI.formatNumber(loo.p95_delta_e00, 2),
                        prior: UI.formatNumber(loo.prior_median_delta_e00, 2)
                    }
                );
        }
        var advice = {
            card: gettext("Print the gamut card to calibrate every mix."),
            second_card: gettext(
                "The squares are not yet predicted well from each other: a second card would help."
            ),
            enough: gettext("A second card would add little.")
        }[c.advice];
        return advice ? text + " " + advice : text;
    };

    /** The gamut card's size, time and filament: of the card made, else the defaults'. */
    UI.gamutCardText = function (job) {
        if (job && job.estimated_print_time_s) {
            var summary = (job.key && job.key.summary) || {};
            var mm = summary.card_mm || [34, 20];
            return _.sprintf(
                gettext(
                    "Your gamut card: %(squares)s squares, %(w)s × %(h)s mm, about %(time)s and %(filament)s mm of filament."
                ),
                {
                    squares: summary.squares || 15,
                    w: UI.formatNumber(mm[0], 0),
                    h: UI.formatNumber(mm[1], 0),
                    time: UI.formatDuration(job.estimated_print_time_s),
                    filament: UI.formatNumber(job.filament_mm || 0, 0)
                }
            );
        }
        return gettext(
            "With the default settings it is 15 squares of 6 mm on a 34 × 20 mm card, about 3 minutes and 17 cm of filament."
        );
    };

    global.ImpressionUI = UI;
})(window);
