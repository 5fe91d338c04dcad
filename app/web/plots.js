/*
 * plots.js - the plots of tcrig's monitor and report, from one data model: the channels, the
 * column layout of a row (see /api/history), the rows (one per recorded scan), the events and
 * the open deviation flags. Uses dygraphs (Debian's libjs-dygraphs).
 *
 *   var model = TcPlots.model(history);    // {channels, columns, rows, ks, events, flags}
 *   var view = TcPlots.build(element, model);
 *   model.rows.push(row); view.redraw();   // after new data
 */
(function (global) {
	"use strict";

	var PHASES = ["initial_hold", "ramp", "final_hold", "done"];
	var COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf",
		"#e377c2", "#7f7f7f", "#bcbd22"];

	function model(h) {
		var m = {
			channels: h.channels, columns: h.columns, rows: h.rows || [], ks: h.ks || [],
			events: h.events || [], flags: h.flags || [], col: {}
		};
		h.columns.forEach(function (name, i) { m.col[name] = i; });
		m.strain = h.channels.filter(function (c) { return c.kind === "strain"; });
		m.temps = h.channels.filter(function (c) { return c.kind !== "strain"; });
		if (!m.ks.length)
			for (var i = 0; i < m.rows.length; i++)
				m.ks.push(i);
		return m;
	}

	/* Start and end of a deviation event ("start 10860.0 s, end 11400.0 s, ..."). */
	function deviationSpan(ev) {
		var a = /start (-?[0-9.]+) s/.exec(ev.text), b = /end (-?[0-9.]+) s/.exec(ev.text);
		return { start: a ? +a[1] : ev.t, end: b ? +b[1] : ev.t };
	}

	function hours(t) { return t / 3600; }

	/* Keeps the plots light: every other old row goes once there are more than max. */
	function thin(m, max) {
		if (m.rows.length <= max)
			return;
		var keep = 2000, n = m.rows.length - keep, rows = [], ks = [];
		for (var i = 0; i < n; i += 2) {
			rows.push(m.rows[i]);
			ks.push(m.ks[i]);
		}
		m.rows = rows.concat(m.rows.slice(n));
		m.ks = ks.concat(m.ks.slice(n));
	}

	function nearestX(xs, x) {
		var lo = 0, hi = xs.length - 1;
		if (hi < 0)
			return null;
		while (hi - lo > 1) {
			var mid = (lo + hi) >> 1;
			if (xs[mid] < x)
				lo = mid;
			else
				hi = mid;
		}
		return Math.abs(xs[lo] - x) <= Math.abs(xs[hi] - x) ? xs[lo] : xs[hi];
	}

	function card(parent, title, id) {
		var box = document.createElement("section");
		box.className = "card plot";
		var h = document.createElement("h3");
		h.textContent = title;
		var div = document.createElement("div");
		div.className = "chart";
		div.id = id;
		var legend = document.createElement("div");
		legend.className = "legend";
		box.appendChild(h);
		box.appendChild(div);
		box.appendChild(legend);
		parent.appendChild(box);
		return { chart: div, legend: legend };
	}

	function build(el, m, opts) {
		opts = opts || {};
		var charts = [], view = { model: m };

		function series(cols, transform) {
			var idx = cols.map(function (c) { return m.col[c]; });
			return m.rows.map(function (r) {
				var out = [hours(r[0])];
				for (var j = 0; j < idx.length; j++) {
					var v = r[idx[j]];
					out.push(v === null || v === undefined ? null : transform ? transform(v) : v);
				}
				return out;
			});
		}

		function spans(channel) {
			var out = [];
			m.events.forEach(function (ev) {
				if (ev.kind === "deviation" && (!channel || ev.channel === channel)) {
					var s = deviationSpan(ev);
					out.push({ start: hours(s.start), end: hours(s.end), open: false });
				}
			});
			m.flags.forEach(function (f) {
				if (!channel || f.channel === channel) {
					var last = m.rows.length ? m.rows[m.rows.length - 1][0] : f.start_s;
					out.push({ start: hours(f.start_s), end: hours(last), open: true });
				}
			});
			return out;
		}

		function underlay(channel) {
			return function (ctx, area, g) {
				spans(channel).forEach(function (s) {
					var x0 = g.toDomXCoord(s.start), x1 = g.toDomXCoord(s.end);
					ctx.fillStyle = s.open ? "rgba(214,39,40,0.22)" : "rgba(255,127,14,0.22)";
					ctx.fillRect(x0, area.y, Math.max(2, x1 - x0), area.h);
				});
			};
		}

		function annotations(channel, xs) {
			var out = [];
			m.events.forEach(function (ev) {
				if (ev.kind !== "deviation" || ev.channel !== channel)
					return;
				var x = nearestX(xs, hours(deviationSpan(ev).start));
				if (x !== null)
					out.push({ series: "measured", x: x, shortText: "D", text: ev.text,
						cssClass: "annotation-deviation", width: 16, height: 16 });
			});
			m.events.forEach(function (ev) {
				if ((ev.kind === "alarm" || ev.kind === "dropout") && ev.channel === channel &&
				    /^sensor fault/.test(ev.text)) {
					var x = nearestX(xs, hours(ev.t));
					if (x !== null)
						out.push({ series: "measured", x: x, shortText: "F", text: ev.text,
							cssClass: "annotation-fault", width: 16, height: 16 });
				}
			});
			return out;
		}

		var common = {
			xlabel: "time (h)", connectSeparatedPoints: false, drawPoints: false,
			strokeWidth: 1.5, labelsSeparateLines: false, legend: "always",
			axes: { x: { valueFormatter: function (x) { return x.toFixed(3) + " h"; } } },
			interactionModel: Dygraph.defaultInteractionModel
		};

		function add(title, id, labels, colsFn, extra) {
			var c = card(el, title, id);
			var o = Object.assign({}, common, { labels: labels, labelsDiv: c.legend }, extra || {});
			var data = colsFn();
			var g = new Dygraph(c.chart, data.length ? data : [[0].concat(labels.slice(1).map(function () { return null; }))], o);
			charts.push({ g: g, data: colsFn, channel: o.channel, id: id });
		}

		m.strain.forEach(function (ch, i) {
			add(ch.name + " — strain (µε)", "plot-" + ch.name.replace(/[^A-Za-z0-9]/g, "_"),
				["t", "measured", "twin"],
				function () { return series(["m:" + ch.name, "p:" + ch.name]); },
				{ ylabel: "µε", colors: [COLORS[i % COLORS.length], "#444"],
				  series: { twin: { strokePattern: Dygraph.DASHED_LINE } },
				  underlayCallback: underlay(ch.name), channel: ch.name });
		});
		var tnames = m.temps.map(function (c) { return c.name; });
		add("chamber and specimen surfaces (°C)", "plot-chamber",
			["t", "setpoint", "chamber air"].concat(tnames),
			function () { return series(["setpoint", "air"].concat(tnames.map(function (n) { return "T:" + n; }))); },
			{ ylabel: "°C", colors: ["#000", "#17becf"].concat(COLORS.slice(1)),
			  series: { setpoint: { strokePattern: Dygraph.DASHED_LINE } } });
		var snames = m.strain.map(function (c) { return c.name; });
		add("α per gauge (10⁻⁶/°C) and R", "plot-alpha",
			["t"].concat(snames.map(function (n) { return "α " + n; })).concat(["R", "R twin"]),
			function () { return series(snames.map(function (n) { return "a:" + n; }).concat(["R", "Rp"])); },
			{ ylabel: "α (10⁻⁶/°C)", y2label: "R", colors: COLORS.slice(0, snames.length).concat(["#000", "#777"]),
			  series: { "R": { axis: "y2" }, "R twin": { axis: "y2", strokePattern: Dygraph.DASHED_LINE } },
			  axes: { y2: { valueRange: [0, 0.5] }, x: common.axes.x } });

		view.redraw = function () {
			thin(m, opts.maxRows || 30000);
			charts.forEach(function (c) {
				var data = c.data();
				if (!data.length)
					return;
				/* annotations first without drawing, then the data, which draws once */
				if (c.channel)
					c.g.setAnnotations(annotations(c.channel, data.map(function (r) { return r[0]; })), true);
				c.g.updateOptions({ file: data });
			});
		};
		view.charts = charts;
		view.redraw();
		return view;
	}

	function fmt(v, digits) {
		return v === null || v === undefined || !isFinite(v) ? "—" : (+v).toFixed(digits);
	}

	function clock(t) {
		if (t === null || t === undefined || !isFinite(t))
			return "—";
		var s = Math.max(0, Math.round(t)), h = Math.floor(s / 3600), mi = Math.floor(s / 60) % 60;
		return h + ":" + (mi < 10 ? "0" : "") + mi + ":" + (s % 60 < 10 ? "0" : "") + (s % 60);
	}

	global.TcPlots = { model: model, build: build, fmt: fmt, clock: clock, PHASES: PHASES,
		deviationSpan: deviationSpan };
})(this);
