"use strict";
// The plan viewer: draws the scene (cmg_ompl.viewer.scene) in SVG with y up and keeps the panel, the slider,
// the timeline and the URL fragment (#step=N) on the current step. The first step is drawn before load ends.
(function () {
  const S = JSON.parse(document.getElementById("scene").textContent);
  const NS = "http://www.w3.org/2000/svg";
  const STEPS_PER_SECOND = 10;
  const last = S.steps.length - 1;
  const $ = (id) => document.getElementById(id);
  const svg = $("world");
  const size = Math.max(S.view[2] - S.view[0], S.view[3] - S.view[1]);
  const dot = 0.008 * size;           // radius of a contact point, and the side of a finger without a size
  const head = 0.018 * size;          // arrow head length at most
  const FINGER_ARROW = "#7f0000";    // darker than the finger squares it starts on
  const TYPICAL_ARROW = 0.2;          // of size: the default arrow scale keeps the median force this short
  const initialView = [S.view[0], -S.view[3], S.view[2] - S.view[0], S.view[3] - S.view[1]];
  let view = initialView.slice();
  let current = 0;
  let timer = null;

  function fmt(x, digits = 3) {
    if (x === null || x === undefined) return "–";
    const text = Number(x).toFixed(digits);
    return /^-0\.?0*$/.test(text) ? text.slice(1) : text;   // no "-0.000"
  }

  const pct = (x) => (x === null || x === undefined) ? "–" : (100 * x).toFixed(0) + " %";
  const pt = (x, y) => x + "," + (-y);  // world (y up) to SVG (y down)

  function el(tag, attrs, parent) {
    const node = document.createElementNS(NS, tag);
    for (const key in attrs) node.setAttribute(key, attrs[key]);
    if (parent) parent.appendChild(node);
    return node;
  }

  function html(tag, text, attrs, parent) {
    const node = document.createElement(tag);
    if (text !== null) node.textContent = text;
    for (const key in attrs || {}) node.setAttribute(key, attrs[key]);
    if (parent) parent.appendChild(node);
    return node;
  }

  function posed(q, points) {
    const c = Math.cos(q[2]), s = Math.sin(q[2]);
    return points.map(([x, y]) => [c * x - s * y + q[0], s * x + c * y + q[1]]);
  }

  function rotate(theta, v) {
    const c = Math.cos(theta), s = Math.sin(theta);
    return [c * v[0] - s * v[1], s * v[0] + c * v[1]];
  }

  const polygon = (points) => "M" + points.map(([x, y]) => pt(x, y)).join("L") + "Z";
  const outlines = S.steps.map((step) => polygon(posed(step.q, S.object)));

  let arrowScale = 1;

  // A force (normal, tangential) along the inward normal n and the tangent t = (n_y, -n_x), scaled to the view.
  function forceVector(n, fn, ft) {
    const k = S.force_scale * arrowScale;
    return [(fn * n[0] + ft * n[1]) * k, (fn * n[1] - ft * n[0]) * k];
  }

  // The largest option of the arrow-scale menu under which the median of the plan's nonzero forces stays
  // TYPICAL_ARROW long: the few large forces then overshoot rather than shrink every other arrow to nothing.
  function defaultArrowScale() {
    const forces = [];
    for (const step of S.steps) {
      for (const f of step.fingers.concat(step.contacts)) {
        const magnitude = Math.hypot(f.fn, f.ft);
        if (magnitude > 0) forces.push(magnitude);
      }
    }
    forces.sort((a, b) => a - b);
    const typical = forces.length ? forces[Math.floor(forces.length / 2)] : 0;
    const options = Array.from($("arrow-scale").options).map((o) => Number(o.value));
    const fits = options.filter((x) => typical * S.force_scale * x <= TYPICAL_ARROW * size);
    return fits.length ? Math.max(...fits) : Math.min(...options);
  }

  function arrow(parent, p, v, colour, cls) {
    const length = Math.hypot(v[0], v[1]);
    if (!(length > 1e-12)) return;
    const h = Math.min(head, 0.35 * length), ux = v[0] / length, uy = v[1] / length;
    const tip = [p[0] + v[0], p[1] + v[1]], base = [tip[0] - h * ux, tip[1] - h * uy];
    const wing = [-uy * 0.45 * h, ux * 0.45 * h];
    el("path", {d: "M" + pt(p[0], p[1]) + "L" + pt(base[0], base[1]), stroke: colour, "stroke-width": 2,
                class: "arrow " + cls}, parent);
    el("path", {d: "M" + pt(tip[0], tip[1]) + "L" + pt(base[0] + wing[0], base[1] + wing[1]) + "L" +
                pt(base[0] - wing[0], base[1] - wing[1]) + "Z", fill: colour, stroke: "none",
                class: "arrow " + cls}, parent);
  }

  function drawStatic() {
    const layer = $("layer-static"), C = S.colours;
    const [xmin, ymin, xmax, ymax] = S.bounds;
    el("rect", {x: xmin, y: -ymax, width: xmax - xmin, height: ymax - ymin, fill: "none", stroke: "#000",
                "stroke-width": 1, "stroke-dasharray": "5 4", opacity: 0.5}, layer);
    for (const obstacle of S.obstacles) {
      el("path", {d: polygon(obstacle), fill: C.obstacle, stroke: C.obstacle_edge, "stroke-width": 1,
                  class: "obstacle"}, layer);
    }
    drawGoalRegion(layer);
    el("path", {id: "start", d: polygon(posed(S.start, S.object)), fill: "none", stroke: C.start,
                "stroke-width": 2}, layer);
    el("path", {id: "goal", d: polygon(posed(S.goal, S.object)), fill: "none", stroke: C.goal, "stroke-width": 2,
                "stroke-dasharray": "6 4"}, layer);
    $("trail").setAttribute("fill", "none");
    $("trail").setAttribute("stroke", C.path);
    $("trail").setAttribute("stroke-width", 1);
    $("trail").setAttribute("opacity", 0.25);
    $("origins").setAttribute("fill", "none");
    $("origins").setAttribute("stroke", C.path);
    $("origins").setAttribute("stroke-width", 1);
    $("origins").setAttribute("stroke-dasharray", "2 3");
    $("body").setAttribute("fill", C.path);
    $("body").setAttribute("fill-opacity", 0.45);
    $("body").setAttribute("stroke", "#000");
    $("body").setAttribute("stroke-width", 1.5);
    if (S.tree) drawTree();
  }

  // The goal ellipse's x-y section (semi-axes of the goal tolerance; a free axis, null, spans the view).
  function drawGoalRegion(layer) {
    const [tx, ty] = S.goal_tolerance, [gx, gy] = S.goal;
    const attrs = {fill: S.colours.goal, "fill-opacity": 0.08, stroke: S.colours.goal, "stroke-width": 1,
                   "stroke-opacity": 0.5, id: "goal-region"};
    if (tx !== null && ty !== null) {
      el("ellipse", {cx: gx, cy: -gy, rx: tx, ry: ty, ...attrs}, layer);
      return;
    }
    const far = 10 * size;
    const x0 = tx === null ? S.view[0] - far : gx - tx, x1 = tx === null ? S.view[2] + far : gx + tx;
    const y0 = ty === null ? S.view[1] - far : gy - ty, y1 = ty === null ? S.view[3] + far : gy + ty;
    el("rect", {x: x0, y: -y1, width: x1 - x0, height: y1 - y0, ...attrs}, layer);
  }

  function drawTree() {
    const xy = S.tree.xy, parents = S.tree.parents;
    let edges = "", nodes = "";
    parents.forEach((parent, k) => {
      if (parent >= 0) edges += "M" + pt(...xy[parent]) + "L" + pt(...xy[k]);
      nodes += "M" + pt(...xy[k]) + "h0";
    });
    const layer = $("layer-tree");
    el("path", {d: edges, fill: "none", stroke: S.colours.tree, "stroke-width": 0.8, opacity: 0.6}, layer);
    el("path", {d: nodes, fill: "none", stroke: S.colours.tree, "stroke-width": 4, "stroke-linecap": "round",
                opacity: 0.7}, layer);
    $("tree-toggle").hidden = false;
  }

  function drawStep(k) {
    const step = S.steps[k], modes = S.colours.modes;
    $("body").setAttribute("d", outlines[k]);
    $("body").setAttribute("data-step", k);
    $("trail").setAttribute("d", outlines.slice(0, k).join(""));
    $("origins").setAttribute("d", "M" + S.steps.slice(0, k + 1).map((s) => pt(s.q[0], s.q[1])).join("L"));
    const contacts = $("layer-contacts"), fingers = $("layer-fingers");
    contacts.replaceChildren();
    fingers.replaceChildren();
    for (const c of step.contacts) {
      arrow(contacts, c.p, forceVector(c.n, c.fn, c.ft), modes[c.mode], "contact-force");
    }
    for (const c of step.contacts) {
      el("circle", {cx: c.p[0], cy: -c.p[1], r: dot, fill: modes[c.mode], stroke: "#000", "stroke-width": 0.8,
                    class: "contact mode-" + c.mode}, contacts);
    }
    const side = S.finger_size > 0 ? S.finger_size : dot * 1.6;
    for (const f of step.fingers) {
      const [p] = posed(step.q, [f.p]);
      el("rect", {x: p[0] - side / 2, y: -p[1] - side / 2, width: side, height: side, fill: S.colours.finger,
                  "fill-opacity": 0.75, stroke: "#000", "stroke-width": 0.8, class: "finger"}, fingers);
      arrow(fingers, p, forceVector(rotate(step.q[2], f.n), f.fn, f.ft), FINGER_ARROW, "finger-force");
    }
  }

  function cell(row, text, cls) {
    return html("td", text, cls ? {class: cls} : {}, row);
  }

  function table(id, head, rows, empty) {
    const node = $(id);
    node.replaceChildren();
    if (!rows.length) {
      html("td", empty, {class: "none"}, html("tr", null, {}, node));
      return;
    }
    if (head.length) {
      const top = html("tr", null, {}, node);
      head.forEach((h) => html("th", h, {}, top));
    }
    rows.forEach((fill) => fill(html("tr", null, {}, node)));
  }

  function useClass(x) {
    return x === null || x === undefined ? "num" : x > 1 + 1e-6 ? "num over" : x > 0.9 ? "num warn" : "num";
  }

  function showPanel(k) {
    const step = S.steps[k], failing = failuresAt[k] || [];
    const label = $("step-label");
    label.textContent = "step " + k + " / " + last;
    label.className = failing.length ? "failing" : "";
    $("event").textContent = "next: " + step.event;
    const [x, y, theta] = step.q;
    table("pose", ["x", "y", "θ (rad)", "θ (°)"], [(row) => {
      [fmt(x), fmt(y), fmt(theta), fmt(theta * 180 / Math.PI, 1)].forEach((t) => cell(row, t, "num"));
    }], "");
    const weight = S.weight;
    table("contacts", ["#", "mode", "fn / W", "ft / W"], step.contacts.map((c, i) => (row) => {
      cell(row, String(i));
      const mode = cell(row, null, "mode mode-" + c.mode);
      html("span", null, {class: "swatch", style: "background:" + S.colours.modes[c.mode]}, mode);
      html("span", S.mode_labels[c.mode], {class: "mode-text", "data-mode": c.mode}, mode);
      cell(row, fmt(c.fn / weight), "num");
      cell(row, fmt(c.ft / weight), "num");
    }), "none");
    const limited = S.finger_fn_max !== null;
    table("fingers", ["finger", "fn / W", "ft / W", "cone", "limit"], step.fingers.map((f) => (row) => {
      cell(row, String(f.finger));
      cell(row, fmt(f.fn / weight), "num");
      cell(row, fmt(f.ft / weight), "num");
      cell(row, pct(f.cone), useClass(f.cone) + " cone");
      cell(row, limited ? pct(f.limit) : "no limit", useClass(f.limit) + " limit");
    }), "none");
    const margin = $("margin");
    margin.textContent = "margin" in step
      ? "stability margin: " + (step.margin === "unbounded" ? "unbounded" : fmt(step.margin) + " W") : "";
    const list = $("step-failures");
    list.replaceChildren();
    failing.forEach((f) => html("li", f.check + ": " + f.reason, {class: "failure"}, list));
  }

  function showPlan() {
    const T = S.stats;
    $("title").textContent = S.name + " (" + S.plane + ")";
    const verdict = $("verdict");
    verdict.textContent = "verifier: " + S.verdict;
    verdict.className = S.valid ? (S.complete ? "valid" : "warn") : "invalid";
    const rows = [["solved", S.solved ? "yes" : "no"], ["seed", S.seed],
                  ["planning time", fmt(S.planning_time_s, 2) + " s"]];
    if (S.simplification_time_s !== null) rows.push(["simplification", fmt(S.simplification_time_s, 2) + " s"]);
    rows.push(["steps", S.steps.length], ["trees", T.trees], ["tree nodes", T.tree_nodes],
              ["path nodes", T.path_nodes], ["contact modes", T.contact_modes_in_path],
              ["distinct contact states", T.distinct_contact_states], ["finger relocations", T.finger_relocations]);
    if ("min_stability_margin" in T) {
      rows.push(["min stability margin", T.min_stability_margin === null ? "unbounded"
                                         : fmt(T.min_stability_margin) + " W"]);
    }
    rows.push(["weight W", fmt(S.weight, 3)], ["μ finger / env", fmt(S.finger_mu, 2) + " / " + fmt(S.env_mu, 2)],
              ["finger force limit", S.finger_fn_max === null ? "none" : fmt(S.finger_fn_max, 2)]);
    table("stats", [], rows.map(([name, value]) => (row) => {
      html("th", name, {}, row);
      cell(row, String(value));
    }), "");
    const text = $("verdict-text");
    text.textContent = S.verdict;
    text.className = verdict.className;
    const list = $("failures");
    S.failures.forEach((f) => {
      const item = html("li", null, {class: "failure"}, list);
      if (f.step === null) {
        item.textContent = "plan: " + f.check + ": " + f.reason;
        return;
      }
      const link = html("a", "step " + f.step, {href: "#step=" + f.step}, item);
      link.addEventListener("click", (event) => { event.preventDefault(); go(f.step); });
      item.append(": " + f.check + ": " + f.reason);
    });
    const legend = $("legend");
    for (const mode of ["fixed", "left", "right", "separate"]) {
      const item = html("span", null, {}, legend);
      html("span", null, {class: "swatch", style: "background:" + S.colours.modes[mode]}, item);
      item.append(S.mode_labels[mode]);
    }
    html("span", "timeline: blue = finger relocation, red = failing step; ←/→ ±1 step, space play; " +
         "drag to pan, wheel to zoom", {}, legend);
  }

  const failuresAt = {};
  S.failures.forEach((f) => { if (f.step !== null) (failuresAt[f.step] = failuresAt[f.step] || []).push(f); });

  function drawTimeline() {
    const line = $("timeline"), n = S.steps.length;
    line.setAttribute("viewBox", "0 0 " + n + " 10");
    S.steps.forEach((step, k) => {
      if (step.event === "relocate") {
        el("rect", {x: k + 0.5, y: 0, width: Math.max(0.08, n / 400), height: 10, fill: "#2c7bb6",
                    class: "relocation-mark", "data-step": k}, line);
      }
    });
    Object.keys(failuresAt).forEach((k) => {
      el("rect", {x: Number(k), y: 5, width: 1, height: 5, fill: "#d7191c", class: "fail-mark", "data-step": k},
         line);
    });
    el("rect", {id: "cursor", x: 0, y: 0, width: 1, height: 10, fill: "#000", opacity: 0.35}, line);
    line.addEventListener("click", (event) => {
      const box = line.getBoundingClientRect();
      go(Math.floor((event.clientX - box.left) / box.width * n));
    });
  }

  function setView(v) {
    view = v;
    svg.setAttribute("viewBox", v.join(" "));
  }

  function go(k, keepHash) {
    current = Math.max(0, Math.min(last, Math.round(k)));
    drawStep(current);
    showPanel(current);
    $("slider").value = current;
    $("cursor").setAttribute("x", current);
    if (!keepHash && location.hash !== "#step=" + current) history.replaceState(null, "", "#step=" + current);
  }

  function fromHash() {
    const match = /^#step=(\d+)$/.exec(location.hash);
    return match ? Number(match[1]) : null;
  }

  function play() {
    if (timer !== null) {
      clearInterval(timer);
      timer = null;
      $("play").textContent = "Play";
      return;
    }
    if (current >= last) go(0);
    $("play").textContent = "Pause";
    timer = setInterval(() => {
      if (current >= last) { play(); return; }
      go(current + 1);
    }, 1000 / (STEPS_PER_SECOND * Number($("speed").value)));
  }

  function svgPoint(x, y) {
    const m = svg.getScreenCTM().inverse();
    return [m.a * x + m.c * y + m.e, m.b * x + m.d * y + m.f];
  }

  function bindPanZoom() {
    let drag = null;
    svg.addEventListener("wheel", (event) => {
      event.preventDefault();
      const [px, py] = svgPoint(event.clientX, event.clientY);
      const f = Math.pow(1.0015, event.deltaY);
      setView([px - (px - view[0]) * f, py - (py - view[1]) * f, view[2] * f, view[3] * f]);
    }, {passive: false});
    svg.addEventListener("pointerdown", (event) => {
      drag = {start: svgPoint(event.clientX, event.clientY), view: view.slice(), id: event.pointerId};
      svg.setPointerCapture(event.pointerId);
      svg.classList.add("dragging");
    });
    svg.addEventListener("pointermove", (event) => {
      if (!drag) return;
      setView(drag.view);
      const [x, y] = svgPoint(event.clientX, event.clientY);
      setView([drag.view[0] - (x - drag.start[0]), drag.view[1] - (y - drag.start[1]), view[2], view[3]]);
    });
    const end = () => { drag = null; svg.classList.remove("dragging"); };
    svg.addEventListener("pointerup", end);
    svg.addEventListener("pointercancel", end);
    $("reset-view").addEventListener("click", () => setView(initialView.slice()));
  }

  function bindControls() {
    const slider = $("slider");
    slider.max = last;
    slider.addEventListener("input", () => go(Number(slider.value)));
    $("play").addEventListener("click", play);
    $("speed").addEventListener("change", () => { if (timer !== null) { play(); play(); } });
    $("show-arrows").addEventListener("change", (event) => {
      svg.classList.toggle("no-arrows", !event.target.checked);
    });
    const scale = $("arrow-scale");
    arrowScale = defaultArrowScale();
    scale.value = String(arrowScale);
    scale.addEventListener("change", () => { arrowScale = Number(scale.value); go(current, true); });
    $("show-tree").addEventListener("change", (event) => {
      $("layer-tree").style.display = event.target.checked ? "" : "none";
    });
    document.addEventListener("keydown", (event) => {
      if (event.target.tagName === "SELECT") return;
      if (event.key === "ArrowRight" || event.key === "ArrowLeft") {
        event.preventDefault();
        go(current + (event.key === "ArrowRight" ? 1 : -1));
      } else if (event.key === " ") {
        event.preventDefault();
        play();
      }
    }, true);
    window.addEventListener("hashchange", () => {
      const k = fromHash();
      if (k !== null && k !== current) go(k, true);
    });
  }

  setView(initialView);
  drawStatic();
  drawTimeline();
  showPlan();
  bindControls();
  bindPanZoom();
  const start = fromHash();
  go(start === null ? 0 : start, start === null);
}());
