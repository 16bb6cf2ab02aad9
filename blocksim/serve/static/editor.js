// blocksim serve: the editor on the explorer's page. The canvas is the server's drawing (the
// SVG of `blocksim draw`), with a handle on every port; each gesture (a block dragged in from
// the palette, moved, renamed or deleted, a wire drawn from an output to an input, a
// parameter typed) is sent to the server, which edits the YAML text, checks it as
// `blocksim validate` does, and answers "edited" with the new text or "refused" with
// validate's message. Undo and redo step through the texts. Plain ES2020, no dependency:
// explorer.js calls the hooks below; this file calls `window.blocksim.send`.
"use strict";

(() => {
  const TOKEN = (document.querySelector('meta[name="blocksim-token"]') || {}).content || "";
  const SVG_NS = "http://www.w3.org/2000/svg";
  const GRID = {x0: 60, y0: 70, dx: 130, dy: 90};  // an empty canvas's cells (SVG units)
  const FIELD_DELAY = 400;  // ms, a parameter field → "set_param"
  const DRAG = 4;           // px the pointer moves before a press is a drag
  const SNAP = 14;          // SVG units from an input port that a wire's end snaps to
  const AHEAD = 40;         // ms a dragged block (a wire's end) rests before it is drawn ahead
  const TYPED = 60;         // ms a name typed rests before its rename is drawn ahead
  const ROOM = {x: 150, y: 110};  // SVG units of free canvas beside and below the drawing

  const $ = (id) => document.getElementById(id);
  const ed = window.blocksimEditor = {
    palette: [], types: new Map(), geometry: null, selected: null, selectedWire: null,
    chosen: new Set(), scope: [],
    undo: [], redo: [], pending: new Map(), timings: [], refusals: [], hooks: null,
  };
  const ui = {
    list: $("palette-list"), search: $("palette-search"), refusal: $("refusal"),
    diagram: $("diagram"), undo: $("undo"), redo: $("redo"), arrange: $("arrange"),
    group: $("group"), groupName: $("group-name"),
    editor: $("editor"), breadcrumb: $("breadcrumb"),
  };
  const bs = () => window.blocksim;
  const make = (tag, attrs, ...children) => {
    const node = document.createElement(tag);
    for (const [key, value] of Object.entries(attrs || {})) {
      if (key === "text") node.textContent = value;
      else if (key === "class") node.className = value;
      else node.setAttribute(key, value);
    }
    node.append(...children.filter((c) => c !== null && c !== undefined));
    return node;
  };
  const svgNode = (tag, attrs) => {
    const node = document.createElementNS(SVG_NS, tag);
    for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, String(value));
    return node;
  };

  // ---------------------------------------------------------------- gestures
  function gesture(op, args, field) {
    const seq = bs().send({type: "gesture", op, args});
    if (seq !== null) ed.pending.set(seq, {op, t0: performance.now(), field: field || null});
    return seq;
  }

  function refuse(messages) {
    ed.refusals.push(messages);
    ui.refusal.textContent = messages.join("\n");
    ui.refusal.hidden = false;
  }

  function clearRefusal() {
    ui.refusal.hidden = true;
    ui.refusal.textContent = "";
  }

  function updateButtons() {
    ui.undo.disabled = !ed.undo.length;
    ui.redo.disabled = !ed.redo.length;
  }

  function step(from, to) {
    if (!from.length) return;
    to.push(ui.editor.value);
    bs().replaceText(from.pop());
    ed.awaiting = {op: from === ed.undo ? "undo" : "redo", t0: performance.now()};
    clearRefusal();
    updateButtons();
  }
  ed.undoStep = () => step(ed.undo, ed.redo);
  ed.redoStep = () => step(ed.redo, ed.undo);
  ui.undo.addEventListener("click", ed.undoStep);
  ui.redo.addEventListener("click", ed.redoStep);
  ui.arrange.addEventListener("click", () => gesture("clear_layout", {}));
  ui.group.addEventListener("click", () => {
    if (ed.chosen.size) gesture("group", {blocks: Array.from(ed.chosen), name: ui.groupName.value.trim()});
  });

  // ---------------------------------------------------------------- palette
  function symbolImage(svg) {
    if (!svg) return make("span", {class: "symbol"});  // the type's name is its symbol
    return make("img", {class: "symbol", alt: "", src: `data:image/svg+xml;charset=utf-8,${encodeURIComponent(svg)}`});
  }

  function renderPalette() {
    const words = ui.search.value.trim().toLowerCase().split(/\s+/).filter(Boolean);
    const families = new Map();
    for (const entry of ed.palette) {
      const hay = `${entry.type} ${entry.family} ${entry.equation} ${entry.summary}`.toLowerCase();
      if (!words.every((w) => hay.includes(w))) continue;
      if (!families.has(entry.family)) families.set(entry.family, []);
      families.get(entry.family).push(entry);
    }
    const groups = [];
    for (const [family, entries] of families) {
      const items = entries.map((entry) => make("div", {
        class: "palette-item", "data-type": entry.type, tabindex: "0", role: "button",
        title: `${entry.type}: ${entry.summary}\n${entry.equation}\ninputs: ${entry.inputs || "(none)"}; outputs: ${entry.outputs || "(none)"}`,
      }, symbolImage(entry.symbol), make("span", {class: "type", text: entry.type}),
         make("span", {class: "equation", text: entry.equation})));
      groups.push(make("details", {class: "family", open: ""},
                       make("summary", {text: `${family} (${entries.length})`}), ...items));
    }
    ui.list.replaceChildren(...(groups.length ? groups : [make("p", {class: "muted", text: "no block type matches"})]));
  }

  async function loadPalette() {
    try {
      const reply = await fetch(`palette?token=${encodeURIComponent(TOKEN)}`);
      ed.palette = await reply.json();
    } catch (error) {
      ui.list.replaceChildren(make("p", {class: "muted", text: `the palette did not load: ${error}`}));
      return;
    }
    ed.types = new Map(ed.palette.map((entry) => [entry.type, entry]));
    renderPalette();
  }
  ui.search.addEventListener("input", renderPalette);

  // ---------------------------------------------------------------- the canvas
  const canvas = () => ui.diagram.querySelector("svg");

  function svgPoint(event) {
    const svg = canvas();
    const matrix = svg && svg.getScreenCTM();
    if (!matrix) return null;
    const point = svg.createSVGPoint();
    point.x = event.clientX;
    point.y = event.clientY;
    return point.matrixTransform(matrix.inverse());
  }

  // a grid coordinate of `value` from the known cells {index: position} (in SVG units)
  function snap(cells, value, start, spacing) {
    const known = Object.entries(cells || {}).map(([k, v]) => [Number(k), Number(v)])
      .sort((a, b) => a[1] - b[1]);
    if (!known.length) return Math.round((value - start) / spacing);
    const gaps = known.slice(1).map(([k, v], i) => (v - known[i][1]) / Math.max(1, k - known[i][0]));
    const each = gaps.length ? gaps.reduce((a, b) => a + b) / gaps.length : spacing;
    if (value <= known[0][1]) return known[0][0] - Math.round((known[0][1] - value) / each);
    const last = known[known.length - 1];
    if (value >= last[1]) return last[0] + Math.round((value - last[1]) / each);
    for (let i = 1; i < known.length; i += 1) {
      const [k1, v1] = known[i];
      const [k0, v0] = known[i - 1];
      if (value <= v1) return k0 + Math.round(((value - v0) / (v1 - v0)) * (k1 - k0));
    }
    return last[0];
  }

  function cellAt(point, except) {
    const g = ed.geometry || {};
    const column = Math.max(0, snap(g.columns, point.x, GRID.x0, GRID.dx));
    let row = snap(g.rows, point.y, GRID.y0, GRID.dy);
    const taken = new Set(Object.entries(g.blocks || {}).filter(([name]) => name !== except)
      .map(([, b]) => `${b.column},${b.row}`));
    while (taken.has(`${column},${row}`)) row += 1;
    return [column, row];
  }

  ed.empty = () => {
    const svg = svgNode("svg", {viewBox: "0 0 720 260", class: "empty-canvas", role: "img",
                                "aria-label": "an empty diagram"});
    const text = svgNode("text", {x: 360, y: 130, "text-anchor": "middle", class: "empty-hint"});
    text.textContent = "drag a block here from the palette";
    svg.append(text);
    ed.geometry = {blocks: {}, columns: {}, rows: {}};
    return svg;
  };

  // the port handles of the geometry, in a layer over the drawing: kept from the drawing
  // before where a port stays (moved where it moved), made where new, none left over
  const placed = new WeakMap();  // a port handle -> its cx and cy as portHandles set them

  function portHandles(svg, geometry) {
    let layer = svg.querySelector(":scope > g.editor-ports");
    if (!layer) layer = svg.appendChild(svgNode("g", {class: "editor-ports"}));
    const kept = new Map(Array.from(layer.children, (h) => [h.dataset.key, h]));
    const fed = new Set(Array.from(svg.querySelectorAll("g.wire[data-target]"), (w) => w.dataset.target));
    for (const [name, block] of Object.entries(geometry.blocks || {})) {
      for (const port of block.ports) {
        const signal = `${name}.${port.port}`;
        const key = `${signal} ${port.io}`;
        const attributes = {cx: String(port.x), cy: String(port.y),
                            class: `port-handle ${port.io}${port.io === "in" && !fed.has(signal) ? " free" : ""}`};
        let handle = kept.get(key);
        kept.delete(key);
        if (!handle) {
          handle = svgNode("circle", {r: 4.5});
          Object.assign(handle.dataset, {key, block: name, port: port.port, io: port.io});
          const title = svgNode("title", {});
          title.textContent = `${signal} (${port.io === "in" ? "input" : "output"})`;
          handle.append(title);
          layer.append(handle);
        }
        // its cx and cy as last set here (nothing else sets them), its class as it is (a
        // wire's drag marks the input it ends on)
        const shown = placed.get(handle) || {};
        for (const [attribute, value] of Object.entries(attributes)) {
          const now = attribute === "class" ? handle.getAttribute("class") : shown[attribute];
          if (now !== value) handle.setAttribute(attribute, value);
        }
        placed.set(handle, attributes);
      }
    }
    for (const handle of kept.values()) handle.remove();
  }

  // the nodes a dragged block's preview moved (its pieces and port handles), brought back
  // by the drawing that answers the gesture, or by its refusal
  const previewed = new Set();

  function unmove() {
    for (const node of previewed) node.removeAttribute("transform");
    previewed.clear();
  }

  function markSelection() {
    const svg = canvas();
    ui.group.disabled = !ed.chosen.size;
    if (!svg) return;
    for (const node of svg.querySelectorAll("g.block[data-block]")) {
      node.classList.toggle("chosen", ed.chosen.has(node.dataset.block));
    }
    for (const node of svg.querySelectorAll(".wire-selected")) node.classList.remove("wire-selected");
    if (ed.selectedWire) {
      for (const node of svg.querySelectorAll("g.wire")) {
        if (node.dataset.source === ed.selectedWire.source && node.dataset.target === ed.selectedWire.target) {
          node.classList.add("wire-selected");
        }
      }
    }
  }

  // ---------------------------------------------------------------- inside a subsystem
  // A subsystem written inline opens on this page: the scope is the path of subsystems open,
  // from the top; the server draws the one it names and makes every gesture in its lines. A
  // file subsystem opens on a page of its own (?file=), which edits and saves that file; the
  // trail (?trail=) is the pages above it, each {file, name}: that page's file and the block
  // that is the next page's file.
  const query = new URLSearchParams(location.search);
  const FILE = query.get("file") || "";
  const TRAIL = (() => {
    try {
      const trail = JSON.parse(query.get("trail") || "[]");
      return Array.isArray(trail) && trail.every((t) => t && typeof t.file === "string" &&
        typeof t.name === "string") ? trail : [];
    } catch (error) { return []; }
  })();

  function openScope(scope) {
    bs().send({type: "open", scope});
  }

  function pageOf(file, trail) {
    return `?token=${encodeURIComponent(TOKEN)}${file ? `&file=${encodeURIComponent(file)}` : ""}` +
      (trail.length ? `&trail=${encodeURIComponent(JSON.stringify(trail))}` : "");
  }

  function openFile(name, written) {
    const file = written.trim().replace(/^(["'])(.*)\1$/, "$2");
    const folder = FILE.includes("/") ? FILE.slice(0, FILE.lastIndexOf("/") + 1) : "";
    location.href = pageOf(folder + file, [...TRAIL, {file: FILE, name}]);
  }

  function showScope(scope) {
    const changed = scope.join("/") !== ed.scope.join("/");
    ed.scope = scope;
    if (changed) {
      ed.chosen.clear();
      ed.selectedWire = null;
    }
    const crumbs = [];  // [name, what a click does, or null for where the canvas is]
    TRAIL.forEach((step, i) => crumbs.push([i ? TRAIL[i - 1].name : "top",
                                            () => { location.href = pageOf(step.file, TRAIL.slice(0, i)); }]));
    crumbs.push([TRAIL.length ? TRAIL[TRAIL.length - 1].name : "top", () => openScope([])]);
    scope.forEach((name, i) => crumbs.push([name, () => openScope(scope.slice(0, i + 1))]));
    crumbs[crumbs.length - 1][1] = null;
    ui.breadcrumb.hidden = crumbs.length < 2;
    ui.breadcrumb.replaceChildren(...crumbs.flatMap(([name, go], i) => {
      const crumb = go ? make("button", {type: "button", class: "crumb linklike", text: name})
        : make("span", {class: "crumb here", text: name, "aria-current": "location"});
      if (go) crumb.addEventListener("click", go);
      return i ? [make("span", {class: "crumb-sep", text: " / "}), crumb] : [crumb];
    }));
  }

  ui.diagram.addEventListener("dblclick", (event) => {
    const name = blockOf(event.target);
    const node = name && canvas().querySelector(`g.block[data-block="${CSS.escape(name)}"]`);
    if (!node || node.dataset.type !== "Subsystem") return;
    event.preventDefault();
    const params = ((bs().diagram.blocks || {})[name] || {}).params || {};
    if (params.diagram === undefined && typeof params.file === "string") openFile(name, params.file);
    else openScope([...ed.scope, name]);
  });

  // ---------------------------------------------------------------- pointer gestures
  let drag = null;  // {kind: "new" | "move" | "wire", ...}

  function blockOf(target) {
    const node = target instanceof Element ? target.closest("[data-block]") : null;
    if (!node || node.classList.contains("port-handle")) return null;
    return node.closest("g.block, g.name, g.block-text") ? node.dataset.block : null;
  }

  function moving(name) {
    const svg = canvas();
    return svg ? Array.from(svg.querySelectorAll("g.block, g.block-text, g.name, circle.port-handle"))
      .filter((node) => node.dataset.block === name) : [];
  }

  ui.list.addEventListener("pointerdown", (event) => {
    const item = event.target instanceof Element ? event.target.closest(".palette-item") : null;
    if (!item || event.button !== 0) return;
    event.preventDefault();
    const ghost = make("div", {class: "palette-ghost", text: item.dataset.type});
    ghost.style.left = `${event.clientX + 6}px`;
    ghost.style.top = `${event.clientY + 6}px`;
    document.body.append(ghost);
    drag = {kind: "new", type: item.dataset.type, ghost};
  });

  ui.diagram.addEventListener("pointerdown", (event) => {
    ed.suppressClick = false;  // a drag released off the block it moved made no click to swallow
    if (event.button !== 0 || !canvas()) return;
    const target = event.target instanceof Element ? event.target : null;
    const handle = target && target.closest("circle.port-handle");
    if (handle && handle.dataset.io === "out") {
      event.preventDefault();
      const svg = canvas();
      const x = handle.getAttribute("cx");
      const y = handle.getAttribute("cy");
      const line = svgNode("line", {x1: x, y1: y, x2: x, y2: y, class: "wire-draft"});
      svg.append(line);
      drag = {kind: "wire", source: `${handle.dataset.block}.${handle.dataset.port}`, line};
      return;
    }
    const name = blockOf(target);
    if (name) {
      drag = {kind: "move", name, x: event.clientX, y: event.clientY, start: svgPoint(event),
              nodes: moving(name), moved: false};
    }
  });

  function nearestInput(point) {
    let best = null;
    for (const handle of canvas().querySelectorAll("circle.port-handle.in")) {
      const d = Math.hypot(Number(handle.getAttribute("cx")) - point.x, Number(handle.getAttribute("cy")) - point.y);
      if (d <= SNAP && (!best || d < best.d)) best = {d, handle};
    }
    return best && best.handle;
  }

  document.addEventListener("pointermove", (event) => {
    if (!drag) return;
    if (drag.kind === "new") {
      drag.ghost.style.left = `${event.clientX + 6}px`;
      drag.ghost.style.top = `${event.clientY + 6}px`;
    } else if (drag.kind === "wire") {
      const point = svgPoint(event);
      if (!point) return;
      drag.line.setAttribute("x2", point.x);
      drag.line.setAttribute("y2", point.y);
      for (const node of canvas().querySelectorAll("circle.port-handle.target")) node.classList.remove("target");
      const near = nearestInput(point);
      if (near) near.classList.add("target");
      const target = near && `${near.dataset.block}.${near.dataset.port}`, wire = drag;
      foresee(wire, target || null, AHEAD, "add_wire", {source: wire.source, target}, () => drag === wire);
    } else if (drag.kind === "move") {
      if (!drag.moved && Math.hypot(event.clientX - drag.x, event.clientY - drag.y) < DRAG) return;
      drag.moved = true;
      const point = svgPoint(event);
      if (!point || !drag.start) return;
      const t0 = performance.now();
      for (const node of drag.nodes) {
        node.setAttribute("transform", `translate(${point.x - drag.start.x} ${point.y - drag.start.y})`);
        previewed.add(node);
      }
      ed.timings.push({op: "preview", ms: performance.now() - t0});
      lookAhead(drag, point);
    }
  });

  // the cell a dragged block lands on, its centre where the pointer has taken it; null off
  // the canvas or without its box
  function landing(done, point) {
    const block = (ed.geometry.blocks || {})[done.name];
    if (!point || !block) return null;
    const [x0, y0, x1, y1] = block.bbox;
    const centre = {x: (x0 + x1) / 2 + point.x - done.start.x, y: (y0 + y1) / 2 + point.y - done.start.y};
    const [column, row] = cellAt(centre, done.name);
    return {column, row, home: column === block.column && row === block.row};
  }

  // a gesture the page is about to make, checked and drawn by the server ahead ("ahead")
  // once `key` has stood for `ms` and `still()` holds: the cell a dragged block rests on,
  // the input a wire's end rests on, a name typed; made as foreseen, its answer is ready,
  // and what the pointer only passes over is never asked for
  function foresee(holder, key, ms, op, args, still) {
    if (key === holder.ahead) return;
    clearTimeout(holder.waiting);
    holder.ahead = key;
    if (key !== null) holder.waiting = setTimeout(() => { if (still()) bs().send({type: "ahead", op, args}); }, ms);
  }

  function lookAhead(done, point) {
    const cell = landing(done, point);
    foresee(done, cell && !cell.home ? `${cell.column},${cell.row}` : null, AHEAD, "move_block",
            cell && {block: done.name, column: cell.column, row: cell.row}, () => drag === done);
  }

  document.addEventListener("pointerup", (event) => {
    const done = drag;
    drag = null;
    if (!done) return;
    if (done.kind === "new") {
      done.ghost.remove();
      const box = ui.diagram.getBoundingClientRect();
      const inside = event.clientX >= box.left && event.clientX <= box.right &&
        event.clientY >= box.top && event.clientY <= box.bottom;
      const point = inside ? svgPoint(event) : null;
      if (point) gesture("add_block", {type_name: done.type, cell: cellAt(point)});
    } else if (done.kind === "wire") {
      clearTimeout(done.waiting);
      const point = svgPoint(event);
      const near = point && nearestInput(point);
      done.line.remove();
      if (near) gesture("add_wire", {source: done.source, target: `${near.dataset.block}.${near.dataset.port}`});
    } else if (done.kind === "move" && done.moved) {
      clearTimeout(done.waiting);
      const cell = landing(done, svgPoint(event));
      if (!cell) return;
      if (cell.home) {
        unmove();
        return;
      }
      ed.suppressClick = true;
      gesture("move_block", {block: done.name, column: cell.column, row: cell.row});
    }
  });

  ui.diagram.addEventListener("click", (event) => {
    if (ed.suppressClick) {
      ed.suppressClick = false;
      event.stopPropagation();
      return;
    }
    const target = event.target instanceof Element ? event.target : null;
    const chosen = blockOf(target);
    if (event.shiftKey && chosen) {  // Shift-click: one more block (or one fewer) to group
      if (ed.chosen.has(chosen)) ed.chosen.delete(chosen); else ed.chosen.add(chosen);
      markSelection();
      event.stopPropagation();
      return;
    }
    const wire = target && target.closest("g.wire, g.label");
    if (wire) {
      const drawn = wire.classList.contains("wire") ? wire
        : canvas().querySelector(`#wire-${CSS.escape(wire.dataset.wire || "")}`);
      if (drawn) {
        ed.selectedWire = {source: drawn.dataset.source, target: drawn.dataset.target};
        markSelection();
      }
    } else if (!blockOf(target)) {
      ed.selectedWire = null;
      markSelection();
    }
  }, true);

  document.addEventListener("keydown", (event) => {
    const typing = event.target instanceof Element && event.target.closest("input, textarea, select");
    if (typing) return;
    const key = event.key.toLowerCase();
    if ((event.ctrlKey || event.metaKey) && key === "z") {
      event.preventDefault();
      if (event.shiftKey) ed.redoStep(); else ed.undoStep();
    } else if ((event.ctrlKey || event.metaKey) && key === "y") {
      event.preventDefault();
      ed.redoStep();
    } else if (event.key === "Delete" || event.key === "Backspace") {
      if (ed.selected) {
        event.preventDefault();
        gesture("delete_block", {name: ed.selected});
      } else if (ed.selectedWire) {
        event.preventDefault();
        gesture("delete_wire", {wire: `${ed.selectedWire.source} -> ${ed.selectedWire.target}`});
        ed.selectedWire = null;
      }
    }
  });

  // ---------------------------------------------------------------- the selected block's fields
  const fieldTimers = {};

  function field(block, key, value, placeholder, doc) {
    const input = make("input", {type: "text", class: "param-field", spellcheck: "false",
                                 autocomplete: "off", "data-block": block, "data-key": key,
                                 placeholder: placeholder || ""});
    input.value = value;
    const message = make("p", {class: "field-msg", hidden: ""});
    let last = value;  // the field's value as last sent, or as shown
    const send = () => {
      clearTimeout(fieldTimers[key]);
      if (input.value === last) return;
      const op = key === "(name)" ? "rename_block" : "set_param";
      const args = op === "rename_block" ? {old: block, new: input.value.trim()}
        : {block, key, value: input.value};
      if (op === "rename_block" && (!args.new || args.new === block)) return;
      last = input.value;
      gesture(op, args, {input, message});
    };
    const typed = {};  // the rename drawn ahead while the name rests typed
    input.addEventListener("input", () => {
      clearTimeout(fieldTimers[key]);
      if (key === "(name)") {  // a name is sent whole, on Enter or leaving the field
        const name = input.value.trim();
        foresee(typed, name && name !== block ? name : null, TYPED, "rename_block",
                {old: block, new: name}, () => document.activeElement === input);
        return;
      }
      fieldTimers[key] = setTimeout(send, FIELD_DELAY);
    });
    // leaving the field sends what it holds at once: a value typed and left (for the next
    // field, or as the panel is drawn again for the block) is never lost
    input.addEventListener("change", send);
    input.addEventListener("keydown", (event) => { if (event.key === "Enter") input.blur(); });
    return make("label", {class: "field", title: doc || ""}, make("span", {class: "key", text: key === "(name)" ? "name" : key}),
                input, message);
  }

  ed.fields = (name, info) => {
    const entry = ed.types.get(info.type) || {params: []};
    const focused = document.activeElement;
    const keep = focused && focused.classList && focused.classList.contains("param-field")
      ? {key: focused.dataset.key, start: focused.selectionStart, end: focused.selectionEnd,
         value: focused.value} : null;
    const given = info.params || {};
    const rows = [field(name, "(name)", name, "", "rename the block: its wires follow")];
    const known = new Set(["type"]);
    for (const param of entry.params) {
      known.add(param.name);
      const shown = param.default === null || param.default === undefined ? "required" : `default ${param.default}`;
      rows.push(field(name, param.name, given[param.name] || "", param.required ? "required" : shown, param.doc));
    }
    for (const [key, value] of Object.entries(given)) {
      if (!known.has(key)) rows.push(field(name, key, value, "", ""));
    }
    const form = make("div", {class: "fields"}, ...rows);
    if (keep) {
      queueMicrotask(() => {
        const again = form.querySelector(`input[data-key="${CSS.escape(keep.key)}"]`);
        if (again) {
          again.value = keep.value;
          again.focus();
          again.setSelectionRange(keep.start, keep.end);  // what was selected stays so
        }
      });
    }
    return form;
  };

  ed.select = (name) => {
    ed.selected = name;
    if (name) {
      ed.selectedWire = null;
      markSelection();
    }
  };

  // ---------------------------------------------------------------- the server's answers
  // room to the right and below the drawing to drop blocks into new columns and rows
  function widen(svg) {
    const box = (svg.getAttribute("viewBox") || "").split(/[\s,]+/).map(Number);
    if (box.length !== 4 || box.some((v) => !Number.isFinite(v)) || !(box[2] > 0)) return;
    const scale = (box[2] + ROOM.x) / box[2];
    svg.setAttribute("viewBox", `${box[0]} ${box[1]} ${box[2] + ROOM.x} ${box[3] + ROOM.y}`);
    const max = parseFloat(svg.style.maxWidth);
    if (Number.isFinite(max)) svg.style.maxWidth = `${max * scale}${svg.style.maxWidth.replace(/^[\d.]+/, "")}`;
  }

  ed.drawn = (svg, message) => {
    ed.geometry = message.geometry || {blocks: {}, columns: {}, rows: {}};
    showScope(Array.isArray(message.scope) ? message.scope.map(String) : []);
    if (svg && !svg.classList.contains("empty-canvas")) {  // a new drawing, or one patched
      unmove();
      widen(svg);
      portHandles(svg, ed.geometry);
    }
    markSelection();
    const now = performance.now();
    for (const [seq, pending] of ed.pending) {
      if (pending.done && seq <= message.seq) {
        ed.timings.push({op: pending.op, ms: now - pending.t0, server: pending.done - pending.t0});
        ed.pending.delete(seq);
      }
    }
    if (ed.awaiting) {
      ed.timings.push({op: ed.awaiting.op, ms: now - ed.awaiting.t0});
      ed.awaiting = null;
    }
    ed.drawnSeq = message.seq;
  };

  ed.edited = (message, before) => {
    ed.undo.push(before);
    ed.redo = [];
    updateButtons();
    clearRefusal();
    const pending = ed.pending.get(message.seq);
    if (pending) {
      pending.done = performance.now();
      if (pending.field) {
        pending.field.input.classList.remove("bad");
        pending.field.message.hidden = true;
      }
    }
    if (message.op === "delete_block") ed.selected = null;
    if (message.op === "group" || message.op === "delete_block") ed.chosen.clear();
    ed.lastEdited = message;
  };

  ed.refused = (message) => {
    const messages = (message.errors || []).map((e) => String(e.message));
    const pending = ed.pending.get(message.seq);
    ed.pending.delete(message.seq);
    if (pending && pending.field) {
      pending.field.input.classList.add("bad");
      pending.field.message.textContent = messages.join("\n");
      pending.field.message.hidden = false;
    }
    refuse(messages);
    unmove();
  };

  ed.hooks = {drawn: ed.drawn, edited: ed.edited, refused: ed.refused, empty: ed.empty,
              fields: ed.fields, select: ed.select};
  Object.assign(ed, ed.hooks);
  loadPalette();
})();
