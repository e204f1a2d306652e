// cmpbench results page: sortable, filterable tables and the per-query drill-down.
// Its data is embedded in the page; figures and CSV files are linked beside it (no network at view time).
(function () {
  "use strict";
  const DATA = JSON.parse(document.getElementById("cmpbench-data").textContent);
  const FILTER_COLUMNS = ["group", "scenario", "planner", "config", "ours config", "status", "A", "B"];
  const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                  "#bcbd22", "#17becf"];
  const SVG = "http://www.w3.org/2000/svg";

  const text = (cell) => cell.textContent.trim();
  const leadingNumber = (s) => { const m = /^[-+]?\d*\.?\d+(e[-+]?\d+)?/i.exec(s); return m ? parseFloat(m[0]) : NaN; };
  const fmt = (x) => (x === null || x === undefined || Number.isNaN(x)) ? "–" : (x === 0 ? "0" : Number(x).toPrecision(3));

  function enhance(table) {
    const headers = Array.from(table.tHead.rows[0].cells);
    const names = headers.map(text);
    const body = table.tBodies[0];
    const rows = Array.from(body.rows);
    names.forEach((name, i) => {  // right-align the columns that hold numbers
      const cells = rows.map((r) => text(r.cells[i] || r.cells[0])).filter((v) => v && v !== "–");
      if (cells.length && cells.every((v) => !Number.isNaN(leadingNumber(v)))) {
        headers[i].classList.add("num");
        rows.forEach((r) => r.cells[i] && r.cells[i].classList.add("num"));
      }
    });
    const bar = document.createElement("div");
    bar.className = "filters";
    const selects = [];
    names.forEach((name, i) => {
      if (!FILTER_COLUMNS.includes(name)) return;
      const values = Array.from(new Set(rows.map((r) => text(r.cells[i])))).sort();
      if (values.length < 2) return;
      const select = document.createElement("select");
      select.dataset.column = name;
      select.setAttribute("aria-label", "filter by " + name);
      select.add(new Option(name + ": all", ""));
      values.forEach((v) => select.add(new Option(v, v)));
      select.addEventListener("change", apply);
      selects.push([i, select]);
      bar.append(select);
    });
    const search = document.createElement("input");
    search.type = "search";
    search.placeholder = "filter rows…";
    search.setAttribute("aria-label", "filter rows by text");
    search.addEventListener("input", apply);
    const count = document.createElement("span");
    count.className = "count";
    bar.append(search, count);
    table.closest(".tablewrap").before(bar);

    function apply() {
      const needle = search.value.toLowerCase();
      let shown = 0;
      rows.forEach((r) => {
        const keep = selects.every(([i, s]) => !s.value || text(r.cells[i]) === s.value) &&
          (!needle || r.textContent.toLowerCase().includes(needle));
        r.hidden = !keep;
        shown += keep ? 1 : 0;
      });
      count.textContent = shown + " of " + rows.length + " rows";
    }

    headers.forEach((th, i) => th.addEventListener("click", () => {
      const descending = th.classList.contains("asc");
      headers.forEach((h) => h.classList.remove("asc", "desc"));
      th.classList.add(descending ? "desc" : "asc");
      const sign = descending ? -1 : 1;
      rows.slice().sort((a, b) => {
        const x = text(a.cells[i]), y = text(b.cells[i]);
        const nx = leadingNumber(x), ny = leadingNumber(y);
        if (!Number.isNaN(nx) && !Number.isNaN(ny)) return sign * (nx - ny);
        if (!Number.isNaN(nx)) return -1;   // numbers before "–"
        if (!Number.isNaN(ny)) return 1;
        return sign * x.localeCompare(y);
      }).forEach((r) => body.append(r));
    }));
    apply();
  }

  // ------------------------------------------------------------------ drill-down
  const pickScenario = document.getElementById("dd-scenario");
  const pickQuery = document.getElementById("dd-query");
  const runsBox = document.getElementById("dd-runs");
  const pictureBox = document.getElementById("dd-picture");

  function el(tag, attrs, parent) {
    const node = document.createElementNS(SVG, tag);
    Object.entries(attrs).forEach(([k, v]) => node.setAttribute(k, v));
    if (parent) parent.append(node);
    return node;
  }

  function panel(title, color) {
    const div = document.createElement("div");
    div.className = "panel";
    const h = document.createElement("h4");
    h.textContent = title;
    h.style.color = color;
    div.append(h);
    pictureBox.append(div);
    return div;
  }

  // Drawn coordinates are integers k (value = origin + k * step), flat, `dim` per point; a
  // path's are differences along it.
  function decode(info, flat, differences) {
    const points = [], acc = new Array(info.dim).fill(0);
    for (let i = 0; i + info.dim <= flat.length; i += info.dim) {
      points.push(acc.map((a, j) => {
        acc[j] = differences ? a + flat[i + j] : flat[i + j];
        return info.origin + acc[j] * info.step;
      }));
    }
    return points;
  }

  function projectedPicture(info, paths) {
    if (!info.cloudPoints) info.cloudPoints = decode(info, info.cloud, false);
    const cloud = info.cloudPoints;
    const all = cloud.concat(...Object.values(paths));
    const xs = all.map((p) => p[0]), ys = all.map((p) => p[1]);
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    const size = 210, pad = 8, scale = (size - 2 * pad) / Math.max(x1 - x0, y1 - y0, 1e-9);
    const X = (p) => (pad + (p[0] - x0) * scale).toFixed(1), Y = (p) => (size - pad - (p[1] - y0) * scale).toFixed(1);
    Object.entries(paths).forEach(([config, path], k) => {
      const color = COLORS[k % COLORS.length];
      const svg = el("svg", {width: size, height: size, viewBox: "0 0 " + size + " " + size, role: "img"},
                     panel(config, color));
      cloud.forEach((p) => el("circle", {cx: X(p), cy: Y(p), r: 0.9, fill: "#c8c8c8"}, svg));
      el("polyline", {points: path.map((p) => X(p) + "," + Y(p)).join(" "), fill: "none", stroke: color,
                      "stroke-width": 2}, svg);
      el("circle", {cx: X(path[0]), cy: Y(path[0]), r: 3.5, fill: "#000"}, svg);
      el("rect", {x: X(path[path.length - 1]) - 3.5, y: Y(path[path.length - 1]) - 3.5, width: 7, height: 7,
                  fill: "#000"}, svg);
    });
  }

  function jointPicture(info, paths) {
    const w = 260, h = 150, pad = 22;
    const values = [].concat(...Object.values(paths).map((p) => [].concat(...p)));
    const lo = Math.min(...values), hi = Math.max(...values), span = Math.max(hi - lo, 1e-9);
    Object.entries(paths).forEach(([config, path], k) => {
      const svg = el("svg", {width: w, height: h, viewBox: "0 0 " + w + " " + h, role: "img"},
                     panel(config, COLORS[k % COLORS.length]));
      el("line", {x1: pad, y1: h - pad, x2: w - 4, y2: h - pad, stroke: "#999"}, svg);
      el("line", {x1: pad, y1: 4, x2: pad, y2: h - pad, stroke: "#999"}, svg);
      const label = el("text", {x: pad, y: h - 6, "font-size": 10, fill: "#555"}, svg);
      label.textContent = "start → goal; joints " + lo.toFixed(2) + " … " + hi.toFixed(2) + " rad";
      for (let j = 0; j < path[0].length; j++) {
        const pts = path.map((q, i) => {
          const x = pad + (w - pad - 6) * (path.length > 1 ? i / (path.length - 1) : 0);
          const y = h - pad - (h - pad - 6) * (q[j] - lo) / span;
          return x.toFixed(1) + "," + y.toFixed(1);
        });
        el("polyline", {points: pts.join(" "), fill: "none", stroke: COLORS[j % COLORS.length],
                        "stroke-width": 1.5}, svg);
      }
    });
  }

  function showQuery() {
    const scenario = pickScenario.value, query = pickQuery.value;
    const runs = (DATA.queries[scenario] || {})[query] || [];
    const columns = ["group", "planner", "repetition", "status", "time (s)", "length", "margin", "reason"];
    const table = document.createElement("table");
    table.className = "data";
    table.id = "dd-table";
    const head = table.createTHead().insertRow();
    columns.forEach((c) => { const th = document.createElement("th"); th.textContent = c; head.append(th); });
    const body = table.createTBody();
    runs.forEach(([group, config, rep, status, time, length, margin, reason]) => {
      const tr = body.insertRow();
      [group, config, rep, status, fmt(time), fmt(length), fmt(margin), reason || ""].forEach((v, i) => {
        const td = tr.insertCell();
        td.textContent = v;
        if (i === 3) td.className = "status-" + status;
      });
    });
    const wrap = document.createElement("div");
    wrap.className = "tablewrap";
    wrap.append(table);
    runsBox.replaceChildren(wrap);
    pictureBox.replaceChildren();
    const info = DATA.paths[scenario];
    const paths = {};
    Object.entries(info ? (info.paths[query] || {}) : {}).forEach(([config, flat]) => {
      paths[config] = decode(info, flat, true);
    });
    if (!Object.keys(paths).length) {
      pictureBox.textContent = info ? "No valid path on this query." : "No stored paths (paths.jsonl) for this scenario.";
    } else if (info.kind === "projected") {
      projectedPicture(info, paths);
    } else {
      jointPicture(info, paths);
    }
  }

  function fillQueries(selected) {
    pickQuery.replaceChildren();
    Object.keys(DATA.queries[pickScenario.value] || {}).forEach((q) => pickQuery.add(new Option(q, q)));
    if (selected) pickQuery.value = selected;
    showQuery();
  }

  function openQuery(scenario, query) {
    pickScenario.value = scenario;
    fillQueries(query);
    document.getElementById("drilldown").scrollIntoView();
  }

  // The table of all runs, from the same data as the drill-down (so the page holds each run once).
  const allRuns = document.getElementById("runs-table");
  if (allRuns) {
    const body = allRuns.tBodies[0];
    Object.entries(DATA.queries).forEach(([scenario, queries]) => {
      Object.entries(queries).forEach(([query, runs]) => {
        runs.forEach(([group, config, rep, status, time, length, margin, reason]) => {
          const tr = body.insertRow();
          tr.dataset.scenario = scenario;
          tr.dataset.query = query;
          [group, scenario, config, query, rep, status, fmt(time), fmt(length), fmt(margin), reason || ""]
            .forEach((v, i) => {
              const td = tr.insertCell();
              td.textContent = v;
              if (i === 5) td.className = "status-" + status;
            });
        });
      });
    });
  }

  document.querySelectorAll("table.data").forEach(enhance);
  if (pickScenario) {
    Object.keys(DATA.queries).forEach((s) => pickScenario.add(new Option(s, s)));
    pickScenario.addEventListener("change", () => fillQueries());
    pickQuery.addEventListener("change", showQuery);
    document.querySelectorAll("tr[data-query]").forEach((tr) =>
      tr.addEventListener("click", () => openQuery(tr.dataset.scenario, tr.dataset.query)));
    if (pickScenario.options.length) fillQueries();
  }
})();
