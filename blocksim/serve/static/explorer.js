// blocksim serve: the live explorer page. Plain ES2020, no framework, no build step, no network
// beyond this page's own server (relative URLs only). The protocol is fixed by the serve plan:
// the page sends "set", "edit", "gesture", "open", "save" and "redraw"; the server answers
// "diagram", "errors", "running", "result", "saved", and "edited" or "refused" to a gesture,
// a drawing as its whole SVG or a patch of the one shown (serve/canvas.py). The canvas's editing
// (palette, gestures, undo) is editor.js's, through `hooks`. Server text goes into the page as textContent only; the diagram's SVG
// (the server drew it) is parsed as XML and imported, never run.
"use strict";

(() => {
  const TOKEN = (document.querySelector('meta[name="blocksim-token"]') || {}).content || "";
  const COLORS = ["#636efa", "#EF553B", "#00cc96", "#ab63fa", "#FFA15A", "#19d3f3", "#FF6692",
                  "#B6E880", "#FF97FF", "#FECB52"];
  const GROUPS = ["error", "scope", "wire"];
  const EMPTY = {
    error: "No error plot: this diagram compares no desired signal with an actual one.",
    scope: "No Scope blocks.",
    wire: "No signals.",
  };
  const PLOT_CONFIG = {displaylogo: false, responsive: true, displayModeBar: "hover",
                       modeBarButtonsToRemove: ["select2d", "lasso2d"]};
  const EDIT_DELAY = 150;   // ms, editor → "edit"
  const BOX_DELAY = 300;    // ms, overrides / array / settings boxes → "set"
  const SVG_NS = "http://www.w3.org/2000/svg";

  const $ = (id) => document.getElementById(id);
  const el = (tag, props, ...children) => {
    const node = document.createElement(tag);
    if (props) {
      for (const [key, value] of Object.entries(props)) {
        if (value === undefined || value === null) continue;
        if (key === "class") node.className = value;
        else if (key === "text") node.textContent = value;
        else if (key === "dataset") Object.assign(node.dataset, value);
        else if (key in node && typeof value !== "string") node[key] = value;
        else node.setAttribute(key, value);
      }
    }
    for (const child of children) if (child !== null && child !== undefined) node.append(child);
    return node;
  };

  const ui = {
    title: $("title"), file: $("file"), modified: $("modified"), description: $("description"),
    status: $("status"), reconnect: $("reconnect"), save: $("save"), exportLink: $("export"),
    diagram: $("diagram"), blockInfo: $("block-info"), params: $("params"),
    overrides: $("overrides"), overridesMsg: $("overrides-msg"), settingsMsg: $("settings-msg"),
    settings: {t_final: $("t_final"), dt: $("dt"), solver: $("solver")},
    runMessage: $("run-message"), wires: $("wires"),
    containers: {error: $("plots-error"), scope: $("plots-scope"), wire: $("plots-wire")},
    gutter: $("gutter"), editor: $("editor"), errors: $("errors"),
  };

  // ---------------------------------------------------------------- state
  const hooks = window.blocksimEditor || {};
  const bs = window.blocksim = {
    socket: null, sent: {}, latencies: [], lastDrawn: -1, client: null, diagram: null,
    ready: false, lastResult: null, setParam: null, send: null, replaceText: null,
  };
  let seq = 0;                 // the client's counter over all messages
  let runSeq = -1;             // the newest set/edit sent: "running…" until it is answered
  let newestResult = -1;       // the newest result seq received (older ones are dropped)
  const sentType = {};         // seq → "set" | "edit" | "save"
  const recorded = new Set();  // seqs whose latency is already recorded
  const userValues = new Map();  // parameter → text the user set (slider moved, array box edited)
  const userRanges = new Map();  // parameter → {min, max} the user typed
  let params = new Map();        // parameter → its description in the latest "diagram"
  let fileText = null;           // the text as the file holds it (on connect, after a save)
  let editorTouched = false;     // the user has typed since the text was loaded
  let errorMarks = new Map();    // line → [messages]
  let errorsFrom = null;         // {type, seq, text} of the message the shown errors answer
  let lastDiagramSeq = null;     // seq of the latest "diagram" (a valid text)
  let statusBackup = null;       // the status a transient note ("saved …") replaces
  let statusTimer = 0;
  let lastState = "connecting";
  const timers = {};
  const debounce = (key, ms, fn) => {
    clearTimeout(timers[key]);
    timers[key] = setTimeout(() => { delete timers[key]; fn(); }, ms);
  };
  const flush = (key, fn) => {
    if (key in timers) { clearTimeout(timers[key]); delete timers[key]; fn(); }
  };

  // ---------------------------------------------------------------- formatting
  function fmt(value) {
    if (Array.isArray(value)) return "[" + value.map(fmt).join(", ") + "]";
    if (typeof value !== "number") return String(value);
    if (!Number.isFinite(value)) return String(value);
    if (value === 0) return "0";
    const a = Math.abs(value);
    if (a >= 1e-3 && a < 1e5) return String(parseFloat(value.toPrecision(4)));
    return value.toExponential(3).replace(/\.?0+e/, "e");
  }

  function duration(seconds) {
    const ms = seconds * 1000;
    if (!Number.isFinite(ms)) return "?";
    if (ms < 1000) return `${Math.round(ms)} ms`;
    return `${(ms / 1000).toFixed(ms < 10000 ? 2 : 1)} s`;
  }

  function plural(n, word) { return `${n} ${word}${n === 1 ? "" : "s"}`; }

  function niceStep(span) {
    if (!(span > 0)) return 0.1;
    const raw = span / 200;
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }

  // ---------------------------------------------------------------- status line
  function setStatus(state, text, title) {
    clearTimeout(statusTimer);
    statusBackup = null;
    lastState = state;
    ui.status.dataset.state = state;
    ui.status.textContent = text;
    ui.status.title = title || text;
    ui.status.classList.toggle("failed", state === "failed");
  }

  function noteStatus(text, ms = 3000) {
    // a transient note ("saved …"): the state stays, the text comes back after `ms`
    if (!statusBackup) statusBackup = {text: ui.status.textContent, title: ui.status.title};
    clearTimeout(statusTimer);
    ui.status.textContent = text;
    ui.status.title = text;
    statusTimer = setTimeout(() => {
      if (statusBackup) {
        ui.status.textContent = statusBackup.text;
        ui.status.title = statusBackup.title;
        statusBackup = null;
      }
    }, ms);
  }

  function markRunning(sent) {
    if (sent === null) return;
    runSeq = sent;
    setStatus("running", "running…");
  }

  // ---------------------------------------------------------------- socket
  function socketUrl() {
    const url = new URL("ws", location.href);
    url.protocol = url.protocol === "https:" ? "wss:" : "ws:";
    const file = new URLSearchParams(location.search).get("file");  // a file subsystem's page
    url.search = "?token=" + encodeURIComponent(TOKEN) + (file ? "&file=" + encodeURIComponent(file) : "");
    url.hash = "";
    return url.href;
  }

  function connect() {
    setStatus("connecting", "connecting…");
    ui.reconnect.hidden = true;
    let ws;
    try {
      ws = new WebSocket(socketUrl());
    } catch (error) {
      setStatus("disconnected", "disconnected", String(error));
      ui.reconnect.hidden = false;
      return;
    }
    bs.socket = ws;
    ws.addEventListener("open", () => { if (bs.socket === ws) ui.save.disabled = false; });
    ws.addEventListener("message", (event) => { if (bs.socket === ws) receive(event.data); });
    ws.addEventListener("close", (event) => {
      if (bs.socket !== ws) return;
      setStatus("disconnected", "disconnected",
                event.reason ? `disconnected: ${event.reason}` : "disconnected");
      ui.reconnect.hidden = false;
      ui.save.disabled = true;
    });
  }

  function send(message) {
    const ws = bs.socket;
    if (!ws || ws.readyState !== WebSocket.OPEN) return null;
    message.seq = ++seq;
    sentType[message.seq] = message.type;
    if (message.type === "set" || message.type === "edit") bs.sent[message.seq] = performance.now();
    ws.send(JSON.stringify(message));
    return message.seq;
  }

  function receive(data) {
    const received = performance.now();
    let message;
    try {
      message = JSON.parse(data);
    } catch (error) {
      return;  // not ours
    }
    if (!message || typeof message !== "object") return;
    switch (message.type) {
      case "diagram": onDiagram(message); break;
      case "errors": onErrors(message); break;
      case "running": onRunning(message); break;
      case "result": onResult(message, received); break;
      case "saved": onSaved(message); break;
      case "edited": onEdited(message); break;
      case "refused": if (hooks.refused) hooks.refused(message); break;
      default: break;
    }
  }

  // ---------------------------------------------------------------- what the page sends
  function parseOverrides() {
    const values = {};
    const problems = [];
    ui.overrides.value.split("\n").forEach((raw, index) => {
      const line = raw.trim();
      if (!line || line.startsWith("#")) return;
      const eq = line.indexOf("=");
      if (eq < 0) {
        problems.push(`line ${index + 1}: "${line}" is not NAME=VALUE`);
        return;
      }
      const name = line.slice(0, eq).trim();
      const value = line.slice(eq + 1).trim();
      if (!/^[A-Za-z_][\w-]*(\.[A-Za-z_][\w-]*)*$/.test(name)) {
        problems.push(`line ${index + 1}: "${name}" is not a name (NAME or block.param)`);
      } else if (!value) {
        problems.push(`line ${index + 1}: ${name} has no value`);
      } else {
        values[name] = value;
      }
    });
    ui.overridesMsg.textContent = problems.length
      ? problems.join("\n") + "\n(not sent until fixed)" : "";
    ui.overridesMsg.hidden = !problems.length;
    ui.overrides.classList.toggle("bad", problems.length > 0);
    return values;
  }

  function currentSettings() {
    const settings = {};
    const problems = [];
    for (const key of ["t_final", "dt"]) {
      const box = ui.settings[key];
      const text = box.value.trim();
      const ok = text === "" || (Number.isFinite(Number(text)) && Number(text) > 0);
      box.classList.toggle("bad", !ok);
      if (!ok) problems.push(`${key}: "${text}" is not a positive number; the file's value is used`);
      settings[key] = ok ? text : "";
    }
    settings.solver = ui.settings.solver.value;
    ui.settingsMsg.textContent = problems.join("\n");
    ui.settingsMsg.hidden = !problems.length;
    return settings;
  }

  function currentValues() {
    const values = {};
    for (const [name, text] of userValues) values[name] = text;
    Object.assign(values, parseOverrides());
    return values;
  }

  // The server answers a change only: a "set" or an "edit" equal to the last one sent would get
  // no reply (and leave "running…" up), so it is not sent.
  let lastSet = null;
  let lastEdit = null;
  const setKey = (values, settings) => JSON.stringify([
    Object.entries(values).sort(([a], [b]) => (a < b ? -1 : a > b ? 1 : 0)),
    Object.entries(settings).sort(([a], [b]) => (a < b ? -1 : a > b ? 1 : 0))]);

  function sendSet(force = false) {
    const values = currentValues();
    const settings = currentSettings();
    const key = setKey(values, settings);
    if (!force && key === lastSet) return;
    const sent = send({type: "set", values, settings});
    if (sent !== null) lastSet = key;
    markRunning(sent);
  }

  function sendEdit() {
    clearTimeout(timers.edit);
    delete timers.edit;
    const text = ui.editor.value;
    if (text === lastEdit) return;
    const sent = send({type: "edit", text});
    if (sent !== null) lastEdit = text;
    markRunning(sent);
  }

  function hasOverrides() {
    const s = currentSettings();
    return userValues.size > 0 || Object.keys(parseOverrides()).length > 0 ||
      Object.values(s).some((v) => v !== "");
  }

  // ---------------------------------------------------------------- "diagram"
  function onDiagram(message) {
    bs.diagram = message;
    if (message.client !== undefined && message.client !== null) bs.client = String(message.client);
    updateExport();
    const title = message.title || message.file || "blocksim";
    ui.title.textContent = title;
    document.title = `${title} · blocksim`;
    ui.file.textContent = message.file || "";
    ui.description.textContent = message.description || "";
    ui.description.hidden = !message.description;

    const fresh = showDrawing(message);  // not when drawn at its gesture already
    if (hooks.drawn) hooks.drawn(fresh ? ui.diagram.querySelector("svg") : null, message);
    const dropped = buildParams(Array.isArray(message.parameters) ? message.parameters : []);
    lastDiagramSeq = message.seq;
    showSettings(message.settings || {}, message.solvers);

    const connectMessage = message.seq === 0 || fileText === null;
    if (connectMessage) {
      // on connect the server sends the file's text: load it unless the user has typed here
      fileText = typeof message.text === "string" ? message.text : "";
      lastEdit = fileText;
      lastSet = setKey({}, {t_final: "", dt: "", solver: ""});  // a new session has none
      if (!editorTouched) setEditorText(fileText);
    }
    updateModified();
    clearErrors();  // a valid text: the marks go
    const selected = ui.blockInfo.dataset.block;
    if (selected && !ui.blockInfo.hidden) showBlock(selected, false);

    if (dropped && !connectMessage) sendSet();  // the server still has the values of the old text
    if (message.draft) showDraft(message);
    if (connectMessage) {
      // the server runs the file on connect; after a reconnect, the page tells the new
      // session what it has (its text, its values)
      runSeq = message.seq || 0;
      newestResult = -1;  // a new session: its seqs start again
      setStatus("running", "running…");
      if (editorTouched && ui.editor.value !== message.text) sendEdit();
      if (hasOverrides()) sendSet();
    }
  }

  // a diagram still being drawn: drawn, not run; what is still to do listed (inputs to wire,
  // parameters to set)
  function showDraft(message) {
    const toDo = Array.isArray(message.to_do) ? message.to_do : [];
    setStatus("draft", `draft: ${plural(toDo.length, "thing")} to do`,
              toDo.map((e) => e.message).join("\n"));
    ui.errors.replaceChildren(...toDo.map((e) => el("li", {class: "info", text: e.message})));
  }

  // a gesture made by the server: its text is the editor's, as if typed (not sent back)
  function onEdited(message) {
    if (typeof message.text !== "string") return;
    const before = ui.editor.value;
    ui.editor.value = message.text;
    lastEdit = message.text;
    editorTouched = true;
    updateGutter();
    updateModified();
    if (hooks.edited) hooks.edited(message, before);
    if (message.geometry) {  // the gesture's drawing, before its "diagram"
      const fresh = showDrawing(message);
      if (hooks.drawn) hooks.drawn(fresh ? ui.diagram.querySelector("svg") : null, message);
    }
  }

  bs.send = (message) => send(message);
  bs.replaceText = (text) => {
    ui.editor.value = text;
    editorTouched = true;
    updateGutter();
    updateModified();
    sendEdit();
  };

  function updateExport() {
    const ok = bs.client !== null;
    ui.exportLink.href = `export?token=${encodeURIComponent(TOKEN)}` +
      (ok ? `&client=${encodeURIComponent(bs.client)}` : "");
    const file = (bs.diagram && bs.diagram.file) ? bs.diagram.file.replace(/\.ya?ml$/i, "") : "blocksim";
    ui.exportLink.setAttribute("download", `${file}-run.zip`);
    ui.exportLink.classList.toggle("disabled", !ok);
    ui.exportLink.setAttribute("aria-disabled", ok ? "false" : "true");
  }

  // ---- the canvas brought to a message's drawing: its whole SVG, or a patch of the one shown
  // (blocksim/serve/canvas.py); true when the canvas changed
  function showDrawing(message) {
    if (typeof message.svg === "string") {
      drawDiagram(message.svg);
      return true;
    }
    if (!message.patch) return false;
    try {
      patchDrawing(message.patch);
    } catch (error) {  // not the drawing the server thinks the page has: ask for all of it
      send({type: "redraw"});
      return false;
    }
    return true;
  }

  // an SVG text parsed as XML (no script runs, nothing loads) and cleaned, or null
  function parseSvg(text) {
    const parsed = new DOMParser().parseFromString(text, "image/svg+xml");
    const root = parsed.documentElement;
    if (!text || !root || root.namespaceURI !== SVG_NS || root.localName !== "svg" ||
        parsed.getElementsByTagName("parsererror").length) return null;
    for (const node of Array.from(root.querySelectorAll("script, foreignObject"))) node.remove();
    for (const node of [root, ...root.querySelectorAll("*")]) {
      for (const attr of Array.from(node.attributes)) {
        const name = attr.name.toLowerCase();
        const value = attr.value.trim().toLowerCase();
        if (name.startsWith("on")) node.removeAttribute(attr.name);
        else if ((name === "href" || name === "xlink:href") && !value.startsWith("#")) {
          node.removeAttribute(attr.name);
        }
      }
    }
    return document.importNode(root, true);
  }

  function decorate(block) {  // a block is a button
    block.setAttribute("tabindex", "0");
    block.setAttribute("role", "button");
    block.setAttribute("aria-label", `block ${block.dataset.block} (${block.dataset.type || ""})`);
  }

  bs.canvasOf = (text) => {  // the canvas drawDiagram makes of an SVG text (the tests ask too)
    const svg = parseSvg(text);
    if (!svg) return null;
    // as wide as the card allows, but a small diagram no larger than drawn
    const width = svg.getAttribute("width");
    if (width && /^\s*[\d.]+\s*(pt|px|mm|cm|in)?\s*$/.test(width)) {
      svg.style.maxWidth = /[a-z]/i.test(width) ? width.trim() : `${width.trim()}px`;
    }
    svg.removeAttribute("width");
    svg.removeAttribute("height");
    svg.setAttribute("role", "img");
    svg.setAttribute("aria-label", "the block diagram");
    for (const block of svg.querySelectorAll("g.block[data-block]")) decorate(block);
    return svg;
  };

  function drawDiagram(text) {
    const svg = bs.canvasOf(text);
    if (!svg) {
      ui.diagram.replaceChildren(hooks.empty ? hooks.empty() :
        el("p", {class: "muted", text: "(no drawing of this diagram)"}));
      return;
    }
    ui.diagram.replaceChildren(svg);
    markSelected(ui.blockInfo.hidden ? null : ui.blockInfo.dataset.block);
  }

  const SLOTS = new Set(["data-bbox", "transform", "x", "y", "cx", "cy", "d", "points"]);

  function nth(root, k) {  // the k-th element of root's tree in document order (root: 0)
    let node = root;
    for (let n = 0; n < k && node; n += 1) {
      if (node.firstElementChild) {
        node = node.firstElementChild;
        continue;
      }
      while (node !== root && !node.nextElementSibling) node = node.parentElement;
      node = node === root ? null : node.nextElementSibling;
    }
    if (!node) throw new Error("a patch names an element the piece does not have");
    return node;
  }

  // a patch of the drawing shown: its size, each piece's op by its index in the drawing
  // shown (["set", i, [[element, attribute, value], ...]]: a piece moved; ["put", i, j,
  // [svg, ...]]: pieces i to j replaced), the glyphs its texts bring and those they drop
  function patchDrawing(patch) {
    const svg = ui.diagram.querySelector("svg");
    const axes = svg && svg.querySelector("#axes_1");
    const defs = svg && svg.querySelector("defs");
    if (!axes || !defs) throw new Error("no drawing to patch");
    const texts = patch.ops.filter((op) => op[0] === "put").flatMap((op) => op[3]);
    let fresh = [], glyphs = [];
    if (texts.length || patch.glyphs.length) {
      const parsed = parseSvg(`<svg xmlns="${SVG_NS}" xmlns:xlink="http://www.w3.org/1999/xlink">` +
                              `<defs>${patch.glyphs.join("")}</defs><g>${texts.join("")}</g></svg>`);
      if (!parsed) throw new Error("a patch that is not SVG");
      glyphs = Array.from(parsed.firstElementChild.children);
      fresh = Array.from(parsed.lastElementChild.children);
      if (fresh.length !== texts.length || glyphs.length !== patch.glyphs.length) {
        throw new Error("a patch's pieces are not one element each");
      }
    }
    const pieces = Array.from(axes.children);
    let next = 0;
    for (const op of patch.ops) {
      if (op[0] === "set") {
        const piece = pieces[op[1]];
        if (!piece) throw new Error("a patch of a piece the drawing does not have");
        for (const [k, name, value] of op[2]) {
          if (SLOTS.has(name)) nth(piece, k).setAttribute(name, value);
        }
        continue;
      }
      const [, i, j, list] = op;
      if (i > pieces.length || j > pieces.length) throw new Error("a patch past the drawing's end");
      for (let k = 0; k < list.length; k += 1) {
        const piece = fresh[next++];
        axes.insertBefore(piece, pieces[i] || null);
        if (piece.matches("g.block[data-block]")) decorate(piece);
      }
      for (let k = i; k < j; k += 1) pieces[k].remove();
    }
    for (const id of patch.drop) {
      const glyph = defs.querySelector(`[id="${CSS.escape(id)}"]`);
      if (glyph) glyph.remove();
    }
    for (const glyph of glyphs) {  // in the order of their ids, as the whole SVG has them
      const after = Array.from(defs.children).find((node) => node.id && node.id > glyph.id);
      defs.insertBefore(glyph, after || null);
    }
    const [width, height] = patch.size;  // as the whole SVG's width="Wpt" gives them
    svg.style.maxWidth = `${width}pt`;
    svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
    const background = svg.querySelector("#figure_1 > rect");
    if (background) {
      background.setAttribute("width", width);
      background.setAttribute("height", height);
    }
    markSelected(ui.blockInfo.hidden ? null : ui.blockInfo.dataset.block);
  }

  function markSelected(name) {
    for (const block of ui.diagram.querySelectorAll("g.block.selected")) block.classList.remove("selected");
    if (!name) return;
    for (const block of ui.diagram.querySelectorAll("g.block[data-block]")) {
      if (block.dataset.block === name) block.classList.add("selected");
    }
  }

  function blockTarget(event) {
    const target = event.target instanceof Element ? event.target : null;
    return target ? target.closest("g.block[data-block], g.block-text[data-block], g.name[data-block]") : null;
  }

  ui.diagram.addEventListener("click", (event) => {
    const target = blockTarget(event);
    if (target) showBlock(target.dataset.block, true);
  });
  ui.diagram.addEventListener("keydown", (event) => {
    if (event.key !== "Enter" && event.key !== " ") return;
    const target = blockTarget(event);
    if (target) { event.preventDefault(); showBlock(target.dataset.block, true); }
  });

  function showBlock(name, toggle) {
    const blocks = (bs.diagram && bs.diagram.blocks) || {};
    const block = Object.prototype.hasOwnProperty.call(blocks, name) ? blocks[name] : null;
    if (hooks.select) hooks.select(block ? name : null);
    if (toggle && !ui.blockInfo.hidden && ui.blockInfo.dataset.block === name) {
      hideBlock();
      return;
    }
    if (!block) {
      if (!toggle) { hideBlock(); return; }
    }
    const info = block || {};
    const heading = el("h3", null, name, " ", el("span", {class: "type", text: info.type || ""}));
    const parts = [heading];
    if (info.equation) parts.push(el("p", {class: "equation", text: info.equation}));
    if (info.line !== undefined && info.line !== null) {
      const jump = el("button", {type: "button", class: "linklike", text: `line ${info.line}`});
      jump.addEventListener("click", () => gotoLine(info.line));
      parts.push(el("p", {class: "muted"}, "defined on ", jump, " of the file"));
    }
    const entries = Object.entries(info.params || {});
    if (hooks.fields && block) {
      parts.push(hooks.fields(name, info));
    } else if (entries.length) {
      const rows = entries.map(([key, value]) => el("tr", null, el("td", {text: key}),
        el("td", {text: typeof value === "string" ? value : JSON.stringify(value)})));
      parts.push(el("table", null, el("tbody", null, ...rows)));
    } else if (block) {
      parts.push(el("p", {class: "muted", text: "no parameters"}));
    } else {
      parts.push(el("p", {class: "muted", text: "(no details for this block)"}));
    }
    const close = el("button", {type: "button", class: "close", text: "×", title: "close"});
    close.setAttribute("aria-label", "close the block's details");
    close.addEventListener("click", hideBlock);
    parts.push(close);
    ui.blockInfo.replaceChildren(...parts);
    ui.blockInfo.dataset.block = name;
    ui.blockInfo.dataset.type = info.type || "";
    ui.blockInfo.hidden = false;
    markSelected(name);
  }

  function hideBlock() {
    if (hooks.select) hooks.select(null);
    ui.blockInfo.hidden = true;
    ui.blockInfo.replaceChildren();
    delete ui.blockInfo.dataset.block;
    markSelected(null);
  }

  document.addEventListener("keydown", (event) => {
    if (event.key === "Escape" && !ui.blockInfo.hidden && document.activeElement !== ui.editor) hideBlock();
  });

  // ---- the parameter panel
  function buildParams(list) {
    let dropped = false;
    const next = new Map();
    for (const p of list) if (p && typeof p.name === "string") next.set(p.name, p);
    // keep what the user set for parameters that are still there, of the same kind
    for (const name of Array.from(userValues.keys())) {
      const p = next.get(name);
      const old = params.get(name);
      if (!p || (old && old.kind !== p.kind) || (p.kind !== "number" && p.kind !== "array")) {
        userValues.delete(name);
        dropped = true;
      }
    }
    for (const name of Array.from(userRanges.keys())) {
      const p = next.get(name);
      if (!p || p.kind !== "number") userRanges.delete(name);
    }
    params = next;

    const focused = document.activeElement;
    const focusKey = focused && ui.params.contains(focused)
      ? {param: focused.dataset.param, role: focused.dataset.role} : null;

    const cells = [];
    if (!params.size) {
      cells.push(el("p", {class: "muted empty", text: "No parameters in this diagram's parameters: section."}));
    } else {
      cells.push(el("div", {class: "head", text: "name"}), el("div", {class: "head", text: "value"}),
                 el("div", {class: "head"}), el("div", {class: "head range", text: "min"}),
                 el("div", {class: "head range", text: "max"}), el("div", {class: "head"}));
    }
    for (const p of params.values()) {
      if (p.kind === "number") cells.push(numberRow(p));
      else if (p.kind === "array") cells.push(arrayRow(p));
      else cells.push(expressionRow(p));
    }
    ui.params.replaceChildren(...cells);
    if (focusKey && focusKey.param) {
      for (const node of ui.params.querySelectorAll("[data-role]")) {
        if (node.dataset.param === focusKey.param && node.dataset.role === focusKey.role) {
          node.focus({preventScroll: true});
        }
      }
    }
    return dropped;
  }

  function nameCell(p) {
    const cell = el("div", {class: "name"});
    if (p.line !== undefined && p.line !== null) {
      const jump = el("button", {type: "button", class: "linklike", text: p.name,
                                 title: `line ${p.line}: ${p.text !== undefined ? p.text : ""}`});
      jump.addEventListener("click", () => gotoLine(p.line));
      cell.append(jump);
    } else {
      cell.textContent = p.name;
    }
    return cell;
  }

  function resetButton(p, onReset) {
    const button = el("button", {type: "button", class: "reset", text: "↺",
                                 title: `back to the file's value (${p.text !== undefined ? p.text : fmt(p.value)})`});
    button.setAttribute("aria-label", `reset ${p.name}`);
    button.addEventListener("click", onReset);
    return button;
  }

  function numberRow(p) {
    const name = p.name;
    const fileValue = Number(p.value);
    const kept = userValues.has(name) ? Number(userValues.get(name)) : NaN;
    const value = Number.isFinite(kept) ? kept : fileValue;
    let min = Number(p.min);
    let max = Number(p.max);
    if (!Number.isFinite(min) || !Number.isFinite(max) || !(min < max)) {
      const span = Math.max(Math.abs(fileValue) || 1, 1e-9);
      min = fileValue >= 0 ? 0 : fileValue - span;
      max = fileValue > 0 ? 2 * fileValue : fileValue + span;
      if (!(min < max)) { min = fileValue - 1; max = fileValue + 1; }
    }
    const range = userRanges.get(name);
    if (range) ({min, max} = range);
    if (Number.isFinite(value)) { min = Math.min(min, value); max = Math.max(max, value); }
    const serverStep = Number(p.step) > 0 ? Number(p.step) : niceStep(max - min);
    const stepFor = (lo, hi) => {
      const n = (hi - lo) / serverStep;
      return n >= 10 && n <= 100000 ? serverStep : niceStep(hi - lo);
    };

    const row = el("div", {class: "row param number", dataset: {param: name}});
    const slider = el("input", {type: "range", class: "slider", dataset: {param: name, role: "slider"}});
    slider.setAttribute("aria-label", name);
    slider.min = String(min);
    slider.max = String(max);
    slider.step = String(stepFor(min, max));
    slider.value = String(value);
    const output = el("output", {text: fmt(value), title: String(value)});
    const minBox = el("input", {type: "number", class: "range-box", step: "any", value: String(min),
                                title: `${name}: the slider's minimum`, dataset: {param: name, role: "min"}});
    const maxBox = el("input", {type: "number", class: "range-box", step: "any", value: String(max),
                                title: `${name}: the slider's maximum`, dataset: {param: name, role: "max"}});
    minBox.setAttribute("aria-label", `${name} minimum`);
    maxBox.setAttribute("aria-label", `${name} maximum`);
    const showOverridden = () => row.classList.toggle("overridden", userValues.has(name));

    slider.addEventListener("input", () => {
      userValues.set(name, slider.value);
      output.textContent = fmt(Number(slider.value));
      output.title = slider.value;
      showOverridden();
      sendSet();
    });
    const onRange = () => {
      const lo = Number(minBox.value);
      const hi = Number(maxBox.value);
      const ok = minBox.value.trim() !== "" && maxBox.value.trim() !== "" &&
        Number.isFinite(lo) && Number.isFinite(hi) && lo < hi;
      minBox.classList.toggle("bad", !ok);
      maxBox.classList.toggle("bad", !ok);
      if (!ok) return;
      const before = userValues.has(name) ? Number(userValues.get(name)) : fileValue;
      userRanges.set(name, {min: lo, max: hi});
      slider.min = String(lo);
      slider.max = String(hi);
      slider.step = String(stepFor(lo, hi));
      const clamped = Math.min(Math.max(before, lo), hi);
      slider.value = String(clamped);
      if (clamped !== before) {
        userValues.set(name, slider.value);
        output.textContent = fmt(Number(slider.value));
        output.title = slider.value;
        showOverridden();
        sendSet();
      }
    };
    minBox.addEventListener("change", onRange);
    maxBox.addEventListener("change", onRange);
    const reset = resetButton(p, () => {
      userValues.delete(name);
      slider.value = String(fileValue);
      output.textContent = fmt(fileValue);
      output.title = String(fileValue);
      showOverridden();
      sendSet();
    });
    row.append(nameCell(p), slider, output, minBox, maxBox, reset);
    showOverridden();
    return row;
  }

  function arrayRow(p) {
    const name = p.name;
    const fileText = p.text !== undefined && p.text !== null ? String(p.text) : fmt(p.value);
    const row = el("div", {class: "row param array", dataset: {param: name}});
    const box = el("input", {type: "text", class: "array wide", spellcheck: false, autocomplete: "off",
                             value: userValues.has(name) ? userValues.get(name) : fileText,
                             dataset: {param: name, role: "array"}});
    box.setAttribute("aria-label", name);
    const showOverridden = () => row.classList.toggle("overridden", userValues.has(name));
    const apply = () => {
      const text = box.value.trim();
      const had = userValues.has(name) ? userValues.get(name) : null;
      if (text === "" || text === fileText.trim()) userValues.delete(name);
      else userValues.set(name, text);
      showOverridden();
      const now = userValues.has(name) ? userValues.get(name) : null;
      if (now !== had) sendSet();
    };
    box.addEventListener("input", () => debounce(`array:${name}`, BOX_DELAY, apply));
    box.addEventListener("change", () => { clearTimeout(timers[`array:${name}`]); delete timers[`array:${name}`]; apply(); });
    const reset = resetButton(p, () => {
      clearTimeout(timers[`array:${name}`]);
      box.value = fileText;
      userValues.delete(name);
      showOverridden();
      sendSet();
    });
    row.append(nameCell(p), box, reset);
    showOverridden();
    return row;
  }

  function expressionRow(p) {
    const row = el("div", {class: "row param expression", dataset: {param: p.name}});
    const expr = el("div", {class: "expr wide", title: "an expression: edit it in the file"},
                    p.text !== undefined && p.text !== null ? String(p.text) : "",
                    " = ", el("b", {text: fmt(p.value)}));
    row.append(nameCell(p), expr, el("div"));
    return row;
  }

  function showSettings(settings, solvers) {
    for (const key of ["t_final", "dt"]) {
      const value = settings[key];
      ui.settings[key].placeholder = value !== undefined && value !== null ? `${fmt(value)} (file)` : "file's";
    }
    const solver = ui.settings.solver;
    for (const name of solvers || []) {
      if (!Array.from(solver.options).some((o) => o.value === name)) {
        solver.append(el("option", {value: name, text: name}));
      }
    }
    const fileSolver = settings.solver ? String(settings.solver) : "";
    solver.options[0].textContent = fileSolver ? `${fileSolver} (file)` : "file's";
    if (fileSolver && !Array.from(solver.options).some((o) => o.value === fileSolver)) {
      solver.append(el("option", {value: fileSolver, text: fileSolver}));
    }
  }

  ui.overrides.addEventListener("input", () => { parseOverrides(); debounce("overrides", BOX_DELAY, () => sendSet()); });
  ui.overrides.addEventListener("change", () => { flush("overrides", sendSet); sendSet(); });
  for (const key of ["t_final", "dt"]) {
    const box = ui.settings[key];
    box.addEventListener("input", () => debounce("settings", BOX_DELAY, () => sendSet()));
    box.addEventListener("change", () => { flush("settings", sendSet); sendSet(); });
  }
  ui.settings.solver.addEventListener("change", () => sendSet());

  bs.setParam = (param, value) => {
    const slider = Array.from(document.querySelectorAll("input.slider[data-param]"))
      .find((node) => node.dataset.param === param);
    if (!slider) throw new Error(`no slider for the parameter ${param}`);
    const number = Number(value);
    if (Number.isFinite(number)) {
      // widen the range rather than clamp a value the caller asked for
      const row = slider.closest(".row");
      if (number < Number(slider.min)) {
        slider.min = String(number);
        if (row) row.querySelector('[data-role="min"]').value = String(number);
      }
      if (number > Number(slider.max)) {
        slider.max = String(number);
        if (row) row.querySelector('[data-role="max"]').value = String(number);
      }
    }
    slider.value = String(value);
    slider.dispatchEvent(new Event("input", {bubbles: true}));
    return seq;  // the seq of the "set" it sent
  };

  // ---------------------------------------------------------------- editor
  const LINE_HEIGHT = () => parseFloat(getComputedStyle(ui.editor).lineHeight) || 19;
  const spacer = el("div", {class: "spacer"});
  ui.gutter.append(spacer);

  function lineCount(text) {
    let n = 1;
    for (let i = text.indexOf("\n"); i >= 0; i = text.indexOf("\n", i + 1)) n += 1;
    return n;
  }

  function updateGutter() {
    const want = lineCount(ui.editor.value);
    let have = ui.gutter.childElementCount - 1;
    if (have < want) {
      const fragment = document.createDocumentFragment();
      for (let n = have + 1; n <= want; n += 1) {
        fragment.append(el("div", {class: "line", dataset: {line: String(n)}, text: String(n)}));
      }
      ui.gutter.insertBefore(fragment, spacer);
    } else {
      while (have > want) { spacer.previousElementSibling.remove(); have -= 1; }
    }
    applyMarks();
    scrollGutter();
  }

  // the gutter scrolled with the text on the next frame: the editor's scrollTop read now,
  // after a new value, would lay the page out at once, and again once the canvas is drawn
  let scrolling = false;
  function scrollGutter() {
    if (scrolling) return;
    scrolling = true;
    requestAnimationFrame(() => { scrolling = false; ui.gutter.scrollTop = ui.editor.scrollTop; });
  }

  function applyMarks() {
    for (const line of ui.gutter.querySelectorAll(".line.error-line")) {
      line.classList.remove("error-line");
      line.removeAttribute("title");
    }
    for (const [n, messages] of errorMarks) {
      const line = ui.gutter.children[n - 1];
      if (line && line !== spacer) {
        line.classList.add("error-line");
        line.title = messages.join("\n");
      }
    }
  }

  function setEditorText(text) {
    ui.editor.value = text;
    editorTouched = false;
    updateGutter();
  }

  function updateModified() {
    ui.modified.hidden = fileText === null || ui.editor.value === fileText;
  }

  function lineStart(text, line) {
    let pos = 0;
    for (let n = 1; n < line; n += 1) {
      const next = text.indexOf("\n", pos);
      if (next < 0) return text.length;
      pos = next + 1;
    }
    return pos;
  }

  function gotoLine(line) {
    const n = Math.max(1, Number(line) || 1);
    const text = ui.editor.value;
    const start = lineStart(text, n);
    const end = text.indexOf("\n", start);
    ui.editor.focus();
    ui.editor.setSelectionRange(start, start);
    const lh = LINE_HEIGHT();
    const top = (n - 1) * lh;
    if (top < ui.editor.scrollTop || top + lh > ui.editor.scrollTop + ui.editor.clientHeight) {
      ui.editor.scrollTop = Math.max(0, top - ui.editor.clientHeight / 3);
    }
    ui.editor.scrollLeft = 0;
    ui.gutter.scrollTop = ui.editor.scrollTop;
    return end;
  }

  let escapeArmed = false;
  ui.editor.addEventListener("keydown", (event) => {
    if (event.key === "Escape") { escapeArmed = true; return; }
    if (event.key === "Tab" && !escapeArmed && !event.shiftKey && !event.ctrlKey &&
        !event.altKey && !event.metaKey) {
      event.preventDefault();
      // YAML indents with spaces; insertText keeps the browser's undo history
      if (!document.execCommand || !document.execCommand("insertText", false, "  ")) {
        ui.editor.setRangeText("  ", ui.editor.selectionStart, ui.editor.selectionEnd, "end");
        ui.editor.dispatchEvent(new Event("input", {bubbles: true}));
      }
      return;
    }
    escapeArmed = false;
  });
  ui.editor.addEventListener("input", () => {
    editorTouched = true;
    updateGutter();
    updateModified();
    debounce("edit", EDIT_DELAY, sendEdit);
  });
  ui.editor.addEventListener("scroll", () => { ui.gutter.scrollTop = ui.editor.scrollTop; });

  // ---------------------------------------------------------------- "errors"
  function onErrors(message) {
    const list = Array.isArray(message.errors) ? message.errors : [];
    // errors of the text (an edit that gave no diagram) stay until a valid text comes; those
    // of values, settings or a save go with the next run
    const type = sentType[message.seq] || "?";
    errorsFrom = {type, seq: message.seq, text: type === "edit" && lastDiagramSeq !== message.seq};
    errorMarks = new Map();
    const items = [];
    for (const error of list) {
      const text = error && error.message !== undefined ? String(error.message) : String(error);
      const line = error && Number.isInteger(error.line) && error.line > 0 ? error.line : null;
      const item = el("li", {text});
      if (line !== null) {
        item.dataset.line = String(line);
        item.title = `go to line ${line}`;
        if (!errorMarks.has(line)) errorMarks.set(line, []);
        errorMarks.get(line).push(text);
      }
      if (error && error.block) item.dataset.block = String(error.block);
      items.push(item);
    }
    ui.errors.replaceChildren(...items);
    applyMarks();
    if (errorsFrom.type === "save" || message.seq >= runSeq) {
      const what = errorsFrom.type === "save" ? "not saved" : "invalid";
      setStatus("invalid", `${what}: ${plural(list.length, "error")}`,
                list.map((e) => (e && e.message) || "").join("\n"));
    }
  }

  function clearErrors() {
    errorMarks = new Map();
    errorsFrom = null;
    ui.errors.replaceChildren();
    applyMarks();
  }

  ui.errors.addEventListener("click", (event) => {
    const item = event.target instanceof Element ? event.target.closest("li[data-line]") : null;
    if (item) gotoLine(Number(item.dataset.line));
  });

  // ---------------------------------------------------------------- "running", "saved"
  function onRunning(message) {
    if (message.seq >= runSeq && lastState !== "running") setStatus("running", "running…");
  }

  function onSaved(message) {
    const text = sentType[message.seq] === "save" && savedText.has(message.seq)
      ? savedText.get(message.seq) : null;
    if (text !== null) fileText = text;
    savedText.delete(message.seq);
    updateModified();
    const backup = message.backup ? ` (backup ${message.backup})` : "";
    noteStatus(`saved${backup}`);
  }

  const savedText = new Map();
  ui.save.addEventListener("click", () => {
    flush("edit", sendEdit);  // the server saves the last text it was sent
    const text = ui.editor.value;
    const sent = send({type: "save"});
    if (sent !== null) savedText.set(sent, text);
  });
  ui.reconnect.addEventListener("click", connect);

  // ---------------------------------------------------------------- "result" and the plots
  function onResult(message, received) {
    message.received = received;
    if (message.status === "cancelled") return;
    if (typeof message.seq !== "number" || message.seq < newestResult) return;
    newestResult = message.seq;
    bs.lastResult = message;
    if (errorsFrom && !errorsFrom.text && (errorsFrom.seq === null || message.seq > errorsFrom.seq)) clearErrors();
    if (message.seq >= runSeq) {
      const failed = message.status === "failed";
      const samples = message.samples !== undefined ? message.samples : (message.t || []).length;
      const parts = [message.engine,
                     message.wall_time !== undefined && message.wall_time !== null ? duration(message.wall_time) : null,
                     plural(samples, "sample")]
        .filter((x) => x !== undefined && x !== null && x !== "");
      if (failed) setStatus("failed", `failed: ${message.message || "the run failed"}`);
      else setStatus("ok", ["ok", ...parts].join(" · "), message.message || undefined);
      if (failed) ui.status.title = `${message.message || ""}\n${parts.join(" · ")}`;
    }
    showRunMessage(message);
    const plots = Array.isArray(message.plots) ? message.plots : [];
    if (message.status === "failed" && !plots.length) {
      // nothing was computed: keep the last plots under the failure's message
      if (!bs.ready) { bs.ready = true; bs.lastDrawn = message.seq; }
      return;
    }
    queueDraw(message);
    updateExport();
  }

  function showRunMessage(message) {
    const failed = message.status === "failed";
    const text = message.message ? String(message.message) : "";
    ui.runMessage.hidden = !text;
    ui.runMessage.classList.toggle("failed", failed);
    ui.runMessage.textContent = failed && Number(message.t_end) > 0
      ? `${text}\n(the plots show the traces up to t = ${fmt(Number(message.t_end))} s)` : text;
  }

  const plotEntries = {error: new Map(), scope: new Map(), wire: new Map()};
  let queued = null;
  let drawing = false;
  let wiresDrawnFor = null;
  let lastFullDraw = 0;
  const breathe = () => new Promise((resolve) => setTimeout(resolve, 0));

  // Drawing starts in a task of its own, after the messages already waiting have been read:
  // of a burst of results only the newest is drawn.
  const wake = new MessageChannel();
  let woken = false;
  wake.port1.onmessage = () => { woken = false; if (!drawing) drawLoop(); };

  function queueDraw(result) {
    queued = result;
    if (!drawing && !woken) { woken = true; wake.port2.postMessage(0); }
  }

  async function drawLoop() {
    drawing = true;
    try {
      while (queued) {
        const result = queued;
        queued = null;
        try {
          await drawResult(result);
        } catch (error) {
          setStatus("failed", `failed: could not draw the plots (${error && error.message ? error.message : error})`);
        }
      }
    } finally {
      drawing = false;
    }
  }

  async function drawResult(result) {
    if (typeof Plotly === "undefined") {
      setStatus("failed", "failed: plotly.js did not load");
      return;
    }
    const groups = {error: [], scope: [], wire: []};
    for (const plot of Array.isArray(result.plots) ? result.plots : []) {
      if (plot && groups[plot.group]) groups[plot.group].push(plot);
    }
    const t = Array.isArray(result.t) ? result.t : [];
    await drawGroup("error", groups.error, t, result.events);
    const t0 = bs.sent[result.seq];
    if (t0 !== undefined && !recorded.has(result.seq)) {
      recorded.add(result.seq);
      const now = performance.now();
      bs.latencies.push({seq: result.seq, ms: now - t0,
                         server_ms: (Number(result.wall_time) || 0) * 1000,
                         draw_ms: result.received !== undefined ? now - result.received : null});
    }
    // a newer result already waiting: draw its error plots first (but never starve the rest)
    const preempt = () => queued && performance.now() - lastFullDraw < 250;
    if (preempt()) return;
    await breathe();
    if (preempt()) return;
    await drawGroup("scope", groups.scope, t, result.events);
    if (ui.wires.open) {
      await breathe();
      if (preempt()) return;
      await drawGroup("wire", groups.wire, t, result.events);
      wiresDrawnFor = result;
    }
    lastFullDraw = performance.now();
    bs.lastDrawn = result.seq;
    bs.ready = true;
    document.documentElement.dataset.ready = "true";
  }

  function traces(plot, t) {
    return (Array.isArray(plot.traces) ? plot.traces : []).map((trace, index) => {
      const k = Number.isInteger(trace.color) ? trace.color : index;
      return {
        type: "scatter", mode: "lines", x: t, y: trace.y, name: String(trace.name),
        line: {color: COLORS[((k % COLORS.length) + COLORS.length) % COLORS.length],
               dash: trace.dash ? "dash" : "solid", width: 1.6},
        connectgaps: false,
      };
    });
  }

  function layout(plot, events) {
    const grid = "#EBF0F8";
    // each event a red tick on the time axis, as the PNG plots mark them
    const shapes = (Array.isArray(events) ? events : []).map((at) => ({
      type: "line", xref: "x", yref: "paper", x0: at, x1: at, y0: 0, y1: 0.05,
      line: {color: "#dc2626", width: 1},
    }));
    return {
      shapes,
      height: 260, autosize: true,
      margin: {l: 62, r: 14, t: 28, b: 40},
      paper_bgcolor: "#ffffff", plot_bgcolor: "#ffffff",
      font: {family: "system-ui, sans-serif", size: 11, color: "#2a3f5f"},
      hovermode: "x unified",
      hoverlabel: {font: {family: "ui-monospace, monospace", size: 11}},
      showlegend: true,
      legend: {orientation: "h", x: 0, xanchor: "left", y: 1.02, yanchor: "bottom", font: {size: 10},
               bgcolor: "rgba(255,255,255,0)"},
      xaxis: {title: {text: "t [s]", standoff: 6}, gridcolor: grid, zerolinecolor: grid,
              linecolor: "#c9d2e0", ticks: "", showline: true},
      yaxis: {type: plot.log ? "log" : "linear", gridcolor: grid, zerolinecolor: grid,
              linecolor: "#c9d2e0", exponentformat: "power", showline: true},
      uirevision: `${plot.id}:${plot.log ? "log" : "linear"}`,
    };
  }

  async function drawGroup(group, plots, t, events) {
    const container = ui.containers[group];
    const entries = plotEntries[group];
    const keep = new Set(plots.map((plot) => String(plot.id)));
    for (const [id, entry] of Array.from(entries)) {
      if (!keep.has(id)) {
        Plotly.purge(entry.div);
        entry.card.remove();
        entries.delete(id);
      }
    }
    const empty = container.querySelector(":scope > p.empty");
    if (!plots.length) {
      if (empty) empty.textContent = EMPTY[group];
      else container.prepend(el("p", {class: "muted empty", text: EMPTY[group]}));
      return;
    }
    if (empty) empty.remove();
    const drawn = [];
    let previous = null;
    for (const plot of plots) {
      const id = String(plot.id);
      let entry = entries.get(id);
      if (!entry) {
        const div = el("div", {class: "plot", dataset: {plotId: id, group}});
        const heading = el("h3");
        const card = el("div", {class: "plot-card", dataset: {group}}, heading, div);
        entry = {card, div, heading};
        entries.set(id, entry);
      }
      const wanted = previous ? previous.nextElementSibling : container.firstElementChild;
      if (wanted !== entry.card) container.insertBefore(entry.card, wanted);
      entry.heading.textContent = plot.title || id;
      entry.heading.title = plot.signal ? `signal ${plot.signal}` : (plot.title || id);
      entry.div.dataset.log = plot.log ? "true" : "false";
      drawn.push(Plotly.react(entry.div, traces(plot, t), layout(plot, events), PLOT_CONFIG));
      previous = entry.card;
    }
    await Promise.all(drawn);
  }

  ui.wires.addEventListener("toggle", () => {
    if (!ui.wires.open) return;
    if (bs.lastResult && wiresDrawnFor !== bs.lastResult) {
      queueDraw(queued || bs.lastResult);
    } else if (typeof Plotly !== "undefined") {
      for (const entry of plotEntries.wire.values()) Plotly.Plots.resize(entry.div);
    }
  });

  // ---------------------------------------------------------------- start
  const header = document.querySelector("header.top");
  const headerHeight = () => document.documentElement.style.setProperty(
    "--header", `${Math.ceil(header.getBoundingClientRect().height)}px`);
  if (header && typeof ResizeObserver !== "undefined") new ResizeObserver(headerHeight).observe(header);
  ui.save.disabled = true;
  updateExport();
  updateGutter();
  for (const group of GROUPS) {
    ui.containers[group].append(el("p", {class: "muted empty", text: "waiting for the first run…"}));
  }
  connect();
})();
