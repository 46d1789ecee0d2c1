// The page of the sylva console: a Leaflet map in metres (CRS.Simple: lat = y, lng = x,
// no web tiles) with the layer pictures the server renders, the detected trees, the harvest
// list, map corrections, planning and the live mission. Everything goes through the
// console's JSON API; the live state comes as server-sent events from /api/stream.
"use strict";

(function () {
  const token = new URLSearchParams(window.location.search).get("token");
  const S = {
    stand: null, trees: [], treeMarkers: {}, harvest: [], consoleVersion: -1,
    overlays: {}, pictureVersion: -1, mission: { run: null, path: [], events: [], plans: [], log: [] },
    drawing: null, readyAt: null, updates: 0, lastMission: null,
  };
  window.sylvaConsole = S;

  // ---- API ----------------------------------------------------------------------------
  async function api(method, path, body, raw) {
    const opts = { method: method, headers: {}, credentials: "same-origin" };
    if (token) opts.headers["Authorization"] = "Bearer " + token;
    if (body !== undefined) {
      if (raw) { opts.body = body; opts.headers["Content-Type"] = "text/plain"; }
      else { opts.body = JSON.stringify(body); opts.headers["Content-Type"] = "application/json"; }
    }
    const r = await fetch(path, opts);
    const type = r.headers.get("content-type") || "";
    const data = type.includes("json") && !path.includes("export") ? await r.json() : await r.text();
    if (!r.ok) throw new Error((data && data.error) || ("HTTP " + r.status));
    return data;
  }
  function withToken(url) { return token ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token) : url; }

  function message(text, kind) {
    const box = document.getElementById("messages");
    const d = document.createElement("div");
    d.className = kind || "info";
    d.textContent = text;
    box.prepend(d);
    while (box.children.length > 4) box.lastChild.remove();
    if (kind !== "error") setTimeout(() => d.remove(), 6000);
  }
  // The stand detection's warnings stay on the page (unlike messages): they say why it found
  // nothing or very little, or why cached trees may be stale, and what to do.
  function showTreesWarnings(lines) {
    const box = document.getElementById("trees-warnings");
    box.replaceChildren();
    if (!lines.length) { box.hidden = true; return; }
    const head = document.createElement("b");
    head.textContent = "Tree detection:";
    const list = document.createElement("ul");
    for (const line of lines) {
      const li = document.createElement("li");
      li.textContent = line;
      list.append(li);
    }
    box.append(head, list);
    box.hidden = false;
  }
  async function act(fn) {
    try { return await fn(); } catch (e) { message(e.message, "error"); return null; }
  }

  // ---- the map --------------------------------------------------------------------------
  // Canvas rendering: a stand has thousands of trees (SVG elements would slow the page).
  const map = L.map("map", { crs: L.CRS.Simple, minZoom: -4, maxZoom: 6, zoomSnap: 0.25, attributionControl: false,
    preferCanvas: true });
  S.map = map;
  L.control.scale({ imperial: false, maxWidth: 150 }).addTo(map);
  const layerControl = L.control.layers(null, null, { collapsed: false }).addTo(map);
  const treeLayer = L.layerGroup().addTo(map);
  const harvestLayer = L.layerGroup().addTo(map);
  const planLayer = L.layerGroup().addTo(map);
  const correctionLayer = L.layerGroup().addTo(map);
  const missionLayer = L.layerGroup().addTo(map);
  layerControl.addOverlay(treeLayer, "Detected trees");
  layerControl.addOverlay(planLayer, "Plans");
  layerControl.addOverlay(correctionLayer, "Corrections");
  layerControl.addOverlay(missionLayer, "Mission");
  const ll = (x, y) => L.latLng(y, x);
  // Container pixel of a map position (the browser tests click there).
  S.toPixel = (x, y) => { const p = map.latLngToContainerPoint(ll(x, y)); return [p.x, p.y]; };

  function footprintAt(pose) {
    const c = Math.cos(pose[2]), s = Math.sin(pose[2]);
    return S.stand.footprint.map(v => ll(pose[0] + c * v[0] - s * v[1], pose[1] + s * v[0] + c * v[1]));
  }

  function pictureUrl(name, version) { return withToken("/api/layers/" + name + ".png?v=" + version); }

  function loadPictures(version) {
    const st = S.stand;
    const bounds = L.latLngBounds(ll(st.min_corner[0], st.min_corner[1]), ll(st.max_corner[0], st.max_corner[1]));
    const visible = ["elevation", "occupancy", "high"];
    const loads = [];
    for (const p of st.pictures) {
      const url = pictureUrl(p.name, version);
      let ov = S.overlays[p.name];
      if (!ov) {
        ov = L.imageOverlay(url, bounds, { opacity: p.name === "elevation" ? 1.0 : 0.75, interactive: false });
        S.overlays[p.name] = ov;
        layerControl.addOverlay(ov, p.title);
        if (visible.includes(p.name)) ov.addTo(map);
      } else if (p.name !== "elevation" && p.name !== "high") {
        ov.setUrl(url);
      }
      if (map.hasLayer(ov) && ov.getElement()) {
        const img = ov.getElement();
        loads.push(new Promise(res => { if (img.complete && img.naturalWidth) res(); else { img.onload = res; img.onerror = res; } }));
      }
    }
    ["elevation", "traversability", "occupancy", "drive_occupancy", "high"].forEach(n => { if (S.overlays[n] && map.hasLayer(S.overlays[n])) S.overlays[n].bringToBack(); });
    if (S.overlays.elevation) S.overlays.elevation.bringToBack();
    S.pictureVersion = version;
    return Promise.all(loads);
  }

  // ---- trees and the harvest list -------------------------------------------------------
  function fmt(v, d) { return v === null || v === undefined ? "-" : Number(v).toFixed(d === undefined ? 2 : d); }

  function drawTrees() {
    treeLayer.clearLayers();
    S.treeMarkers = {};
    for (const t of S.trees) {
      const r = 3 + 18 * (t.dbh_m || 0.1);
      const m = L.circleMarker(ll(t.x, t.y), { radius: r, color: "#5a3200", weight: 1.5, fillColor: "#a0522d",
        fillOpacity: 0.8, bubblingMouseEvents: false });
      m.bindPopup(() => "<b>" + t.id + "</b><br>x " + fmt(t.x) + " m, y " + fmt(t.y) + " m<br>DBH " +
        (t.dbh_m ? fmt(t.dbh_m * 100, 1) + " cm" : "unknown") + "<br>detection score " + fmt(t.score, 2));
      m.on("click", e => {
        // Drawing: the corner where the pointer is (Leaflet gives a small marker's centre as e.latlng).
        if (S.drawing) { addVertex(map.mouseEventToLatLng(e.originalEvent)); m.closePopup(); return; }
        if (!S.harvest.some(h => h.id === t.id)) act(() => api("POST", "/api/harvest/add", { id: t.id }).then(r => showHarvest(r.harvest)));
      });
      m.addTo(treeLayer);
      S.treeMarkers[t.id] = m;
    }
  }

  function showHarvest(list) {
    S.harvest = list;
    const ol = document.getElementById("harvest");
    ol.innerHTML = "";
    harvestLayer.clearLayers();
    list.forEach((t, i) => {
      const li = document.createElement("li");
      li.dataset.id = t.id;
      li.innerHTML = "<span class='tid'></span> (" + fmt(t.x, 1) + ", " + fmt(t.y, 1) + ") " +
        (t.dbh_m ? fmt(t.dbh_m * 100, 0) + " cm " : "") +
        "<button data-a='up' title='earlier'>&uarr;</button><button data-a='down' title='later'>&darr;</button>" +
        "<button data-a='rm' title='remove'>&times;</button>";
      li.querySelector(".tid").textContent = t.id;
      li.querySelectorAll("button").forEach(b => b.onclick = () => editHarvest(i, b.dataset.a));
      ol.appendChild(li);
      L.marker(ll(t.x, t.y), { icon: L.divIcon({ className: "order-label", html: String(i + 1), iconSize: [16, 16],
        iconAnchor: [-6, 18] }), interactive: false }).addTo(harvestLayer);
    });
  }

  function editHarvest(i, action) {
    const list = S.harvest.slice();
    if (action === "rm") return act(() => api("DELETE", "/api/harvest/" + encodeURIComponent(list[i].id)).then(r => showHarvest(r.harvest)));
    const j = action === "up" ? i - 1 : i + 1;
    if (j < 0 || j >= list.length) return;
    [list[i], list[j]] = [list[j], list[i]];
    act(() => api("PUT", "/api/harvest", { trees: list.map(t => ({ id: t.id, x: t.x, y: t.y, dbh_m: t.dbh_m })) })
      .then(r => showHarvest(r.harvest)));
  }

  function download(name, text) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(new Blob([text], { type: "text/plain" }));
    a.download = name;
    document.body.appendChild(a); a.click(); a.remove();
  }

  // ---- corrections ------------------------------------------------------------------------
  function setDrawing(on) {
    if (S.drawing) { S.drawing.line.remove(); S.drawing.dots.remove(); }
    S.drawing = on ? { points: [], line: L.polygon([], { color: "#f0f", weight: 2, dashArray: "4" }).addTo(map),
      dots: L.layerGroup().addTo(map) } : null;
    document.getElementById("finish-correction").disabled = !on;
    document.getElementById("cancel-correction").disabled = !on;
    document.getElementById("draw-correction").disabled = on;
    document.getElementById("draw-hint").textContent = on ? "Click the polygon's corners on the map, then Finish." : "";
    map.getContainer().style.cursor = on ? "crosshair" : "";
  }
  function addVertex(latlng) {
    S.drawing.points.push([latlng.lng, latlng.lat]);
    S.drawing.line.setLatLngs(S.drawing.points.map(p => ll(p[0], p[1])));
    L.circleMarker(latlng, { radius: 3, color: "#f0f", interactive: false }).addTo(S.drawing.dots);
  }
  map.on("click", e => { if (S.drawing) addVertex(e.latlng); });

  function showCorrections(list) {
    correctionLayer.clearLayers();
    const ol = document.getElementById("corrections");
    ol.innerHTML = "";
    const colours = { traversable: "#0a0", not_traversable: "#d00", unknown: "#888" };
    for (const c of list) {
      L.polygon(c.polygon.map(p => ll(p[0], p[1])), { color: colours[c.mode], weight: 2, fillOpacity: 0.1,
        interactive: false }).addTo(correctionLayer);
      const li = document.createElement("li");
      li.textContent = c.mode + " (" + c.polygon.length + " vertices) ";
      const b = document.createElement("button");
      b.textContent = "remove";
      b.onclick = () => act(() => api("DELETE", "/api/corrections/" + c.index).then(applied));
      li.appendChild(b);
      ol.appendChild(li);
    }
  }
  function showOccupancy(o) {
    document.getElementById("occupancy-stats").textContent =
      "occupancy: " + o.obstacle + " obstacle, " + o.free + " free, " + o.unknown + " unknown cells";
    document.getElementById("occupancy-stats").dataset.obstacle = o.obstacle;
  }
  function applied(r) {
    showCorrections(r.corrections);
    showOccupancy(r.occupancy);
    message("occupancy recomputed in " + fmt(r.recompute_s, 2) + " s: " + r.occupancy_before.obstacle + " -> " +
      r.occupancy.obstacle + " obstacle cells; saved to " + r.file);
  }

  // ---- planning -----------------------------------------------------------------------
  function showPlanning(p) {
    const table = document.getElementById("plan-results");
    table.innerHTML = "";
    planLayer.clearLayers();
    if (p.status === "idle") return;
    const head = table.insertRow();
    head.innerHTML = "<td colspan=3>planning: " + p.status + " (" + p.done + " of " + p.total + ")" +
      (p.error ? " - " + p.error : "") + "</td>";
    for (const r of p.results) {
      const row = table.insertRow();
      row.dataset.id = r.tree_id;
      row.dataset.status = r.status;
      const a = r.approach_poses;
      let text;
      if (r.status === "success") {
        text = "approach (" + fmt(r.approach_pose[0], 1) + ", " + fmt(r.approach_pose[1], 1) + "), path " +
          fmt(r.lengths_m.d_final, 1) + " m";
        L.polyline(r.path.map(q => ll(q[0], q[1])), { color: "#06c", weight: 2 }).addTo(planLayer);
        L.polygon(footprintAt(r.approach_pose), { color: "#06c", weight: 1, fillOpacity: 0.15, interactive: false }).addTo(planLayer);
      } else {
        text = r.status + ": " + a.candidates + " candidates, " + a.removed_unreachable + " unreachable, " +
          a.removed_in_collision + " in collision, " + a.removed_by_grab_check + " by the grab check, " +
          a.removed_by_heuristics + " by heuristics, " + a.feasible + " feasible" +
          (r.message && r.status !== "no_approach_pose" ? " (" + r.message + ")" : "");
      }
      row.innerHTML = "<td></td><td>" + r.status + "</td><td></td>";
      row.cells[0].textContent = r.tree_id;
      row.cells[2].textContent = text;
    }
  }
  function showOptimisation(o) {
    const d = document.getElementById("optimise-result");
    if (!o) { d.textContent = ""; return; }
    d.textContent = "optimised order (" + o.method + "): " + o.order.join(", ") + "; path " +
      fmt(o.optimised_length_m, 1) + " m instead of " + fmt(o.operator_length_m, 1) + " m: saves " +
      fmt(o.saved_m, 1) + " m (" + fmt(o.saved_percent, 1) + " %)" +
      (o.skipped.length ? "; no approach: " + o.skipped.map(s => s.id + " (" + s.reason + ")").join(", ") : "");
  }

  // ---- the mission --------------------------------------------------------------------
  const missionDraw = {
    path: L.polyline([], { color: "#e60", weight: 3 }).addTo(missionLayer),
    plans: L.layerGroup().addTo(missionLayer),
    footprint: L.polygon([], { color: "#000", weight: 2, fillColor: "#fc0", fillOpacity: 0.6, interactive: false }).addTo(missionLayer),
  };

  function showMission(m) {
    const M = S.mission;
    if (m.run !== M.run) {
      S.mission = { run: m.run, path: [], events: [], plans: [], log: [], targets: m.targets || [] };
      missionDraw.path.setLatLngs([]);
      missionDraw.plans.clearLayers();
      missionDraw.footprint.setLatLngs([]);
      document.getElementById("mission-log").textContent = "";
    }
    const R = S.mission;
    if (m.targets) R.targets = m.targets;
    for (const p of m.path) { R.path.push(p); missionDraw.path.addLatLng(ll(p[1], p[2])); }
    for (const q of m.plans) {
      R.plans.push(q);
      L.polyline(q.poses.map(v => ll(v[0], v[1])), { color: "#06c", weight: 2, dashArray: "6 4" }).addTo(missionDraw.plans);
    }
    const logEl = document.getElementById("mission-log");
    for (const line of m.log) { R.log.push(line); logEl.textContent += line + "\n"; }
    for (const e of m.events) R.events.push(e);
    if (m.log.length) logEl.scrollTop = logEl.scrollHeight;

    const st = m.state || {};
    const phase = m.phase;
    S.lastMission = m;
    document.getElementById("mission-phase").textContent = phase + (m.error ? ": " + m.error : "");
    document.getElementById("mission-status").textContent = st.status ? st.status + (st.stop_engaged ? " (operator STOP)" : "") : "-";
    document.getElementById("mission-task").textContent = st.task ? st.task.task + " (" + st.task.tree + ")" : "-";
    document.getElementById("mission-mode").textContent = st.mode || "-";
    document.getElementById("mission-mode").dataset.mode = st.mode || "";
    document.getElementById("mission-speed").textContent = st.speed_mps !== undefined ? fmt(st.speed_mps, 2) + " m/s" : "-";
    document.getElementById("mission-speed").dataset.speed = st.speed_mps !== undefined ? st.speed_mps : "";
    document.getElementById("mission-time").textContent = st.machine_time_s !== undefined ?
      fmt(st.machine_time_s, 1) + " s machine, " + fmt(st.wall_time_s, 0) + " s wall" : "-";
    if (st.pose) missionDraw.footprint.setLatLngs(footprintAt(st.pose));
    const table = document.getElementById("mission-trees");
    table.innerHTML = "";
    for (const t of st.trees || []) {
      const row = table.insertRow();
      row.dataset.id = t.id;
      row.dataset.phase = t.phase;
      row.innerHTML = "<td></td><td></td><td></td>";
      row.cells[0].textContent = t.id;
      row.cells[1].textContent = t.phase;
      row.cells[1].className = "phase-" + t.phase;
      row.cells[2].textContent = t.status === "skipped" ? t.reason + (t.detail ? ": " + t.detail : "") :
        (t.machine_time_s ? fmt(t.machine_time_s, 0) + " s" : "");
    }
    const running = phase === "running" || phase === "preparing";
    document.getElementById("mission-start").disabled = running || !S.stand.mission_available;
    document.getElementById("mission-stop").disabled = !running || !!st.stop_engaged;
    document.getElementById("mission-resume").disabled = !running || !st.stop_engaged;
    document.getElementById("mission-abort").disabled = !running;
  }

  function showConsole(c) {
    S.consoleVersion = c.version;
    showHarvest(c.harvest);
    showCorrections(c.corrections);
    showOccupancy(c.occupancy);
    showPlanning(c.planning);
    showOptimisation(c.optimisation);
    if (c.version !== S.pictureVersion) loadPictures(c.version);
  }

  function connect() {
    const es = new EventSource(withToken("/api/stream"));
    es.onmessage = ev => {
      const msg = JSON.parse(ev.data);
      S.updates += 1;
      if (msg.console) showConsole(msg.console);
      if (msg.mission) showMission(msg.mission);
    };
    es.onerror = () => { /* the browser reconnects by itself; the server sends the whole state again */ };
    S.stream = es;
  }

  // ---- buttons ------------------------------------------------------------------------
  function on(id, fn) { document.getElementById(id).addEventListener("click", fn); }
  on("optimise", () => { message("optimising the order (MissionPlanner)..."); act(() => api("POST", "/api/harvest/optimise").then(o => { showOptimisation(o); })); });
  on("plan", () => act(() => api("POST", "/api/plan").then(showPlanning)));
  on("export-csv", () => act(() => api("GET", "/api/harvest/export?format=csv").then(t => download("harvest.csv", t))));
  on("export-geojson", () => act(() => api("GET", "/api/harvest/export?format=geojson").then(t => download("harvest.geojson", t))));
  document.getElementById("import-file").addEventListener("change", ev => {
    const f = ev.target.files[0];
    if (!f) return;
    const fmtName = f.name.toLowerCase().endsWith(".csv") ? "csv" : "geojson";
    f.text().then(text => act(() => api("POST", "/api/harvest/import?format=" + fmtName, text, true).then(r => showHarvest(r.harvest))));
    ev.target.value = "";
  });
  on("draw-correction", () => setDrawing(true));
  on("cancel-correction", () => setDrawing(false));
  on("finish-correction", () => {
    const pts = S.drawing.points;
    const mode = document.getElementById("correction-mode").value;
    setDrawing(false);
    act(() => api("POST", "/api/corrections", { polygon: pts, mode: mode }).then(applied));
  });
  on("mission-start", () => act(() => api("POST", "/api/mission/start", { machine: document.getElementById("mission-machine").value })
    .then(r => message("mission started on " + r.trees.join(", ")))));
  on("mission-stop", () => act(() => api("POST", "/api/mission/command", { command: "stop" })));
  on("mission-resume", () => act(() => api("POST", "/api/mission/command", { command: "resume" })));
  on("mission-abort", () => act(() => api("POST", "/api/mission/command", { command: "abort" })));

  // ---- start ------------------------------------------------------------------------------
  async function init() {
    const [stand, trees] = await Promise.all([api("GET", "/api/stand"), api("GET", "/api/trees")]);
    S.stand = stand;
    S.timing = { data_ms: performance.now() };
    document.getElementById("mission-machine").value = stand.machine;
    S.trees = trees.trees;
    document.getElementById("stand-name").textContent = stand.folder.split("/").pop() + " (" + stand.cells_x +
      " x " + stand.cells_y + " cells, " + stand.resolution_m + " m)";
    map.fitBounds(L.latLngBounds(ll(stand.min_corner[0], stand.min_corner[1]), ll(stand.max_corner[0], stand.max_corner[1])));
    drawTrees();
    S.timing.trees_ms = performance.now();
    L.polygon(footprintAt(stand.start_pose), { color: "#333", weight: 1, dashArray: "3", fillOpacity: 0.05, interactive: false }).addTo(planLayer);
    if (!stand.mission_available) message(stand.mission_unavailable_reason);
    if (!trees.trees.length) message("no detected trees: start the console with --trees CSV or --cloud CLOUD");
    showTreesWarnings(trees.warnings || []);
    await loadPictures(0);
    S.readyAt = performance.now();
    document.body.dataset.ready = "1";
    connect();
  }
  init().catch(e => message("the console could not load: " + e.message, "error"));
})();
