"""The lecture's notation for a diagram: what each box shows and what each wire is called.

Symbols are matplotlib mathtext (the part between `$...$`). A wire is named after the signal
its source computes, derived from the block types the way the lecture writes them: the
planner gives mu_d, mu_d_dot (task space: its signals reach J^-1, or meet FK's mu, through
Sums, Gains and Functions) or q_d, q_d_dot (joint space), FK gives mu, the
robot q, J^-1(q) gives qdot; a Sum of "+-" of x_d and x gives x_tilde, a Gain K of x gives
K x, an Integrator of x gives the integral of x. A block's YAML `label:` names its output:
a text for a block with one output, or a mapping of output port to text; `box:` in that
mapping replaces the text in the block's box.
"""

from __future__ import annotations

import re

from ..errors import DiagramError

GREEK = ("alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi pi rho "
         "sigma tau upsilon phi chi psi omega Gamma Delta Theta Lambda Xi Pi Sigma Upsilon "
         "Phi Psi Omega").split()
ALIASES = {"lam": "lambda", "Lam": "Lambda", "gam": "gamma", "eps": "epsilon", "om": "omega"}
TASK = {"forward_kinematics", "task_space"}  # roles whose input shows a planner works in task space
SHORT = 16  # a Sum of longer terms is called by its block name instead


def symbol(name: str) -> str:
    """A parameter name as mathtext: Gamma -> \\Gamma, lam -> \\lambda, Kp -> K_p, k_p -> k_p."""
    base, _, sub = name.partition("_")
    if not sub:
        match = re.fullmatch(r"([A-Z])([a-z0-9]{1,2})", name) or re.fullmatch(r"([a-z])(\d+)", name)
        if match and ALIASES.get(name, name) not in GREEK:
            base, sub = match.groups()
    base = ALIASES.get(base, base)
    head = f"\\{base}" if base in GREEK else base if len(base) == 1 else f"\\mathrm{{{base}}}"
    return f"{head}_{{{sub}}}" if sub else head


def _plain_length(math: str) -> int:
    """Roughly how many characters `math` shows (commands count as one)."""
    return len(re.sub(r"\\[A-Za-z]+", "x", re.sub(r"[{}_^ ]|\\,", "", math)))


class Notation:
    """Box texts and signal symbols of one built diagram."""

    def __init__(self, diagram, space=None):
        """`space`: each planner's space as the flattened diagram's Notation found it, for a
        picture that shows its subsystems as boxes (the drawing and the plots then agree)."""
        self.diagram = diagram
        self.feeds = {(w.target, w.target_port): w for w in diagram.wires}
        self.hints = {name: self._hint(name) for name in diagram.blocks}
        self.space = space if space is not None else {
            name: self._space(name) for name, block in diagram.blocks.items()
            if "planner" in block.roles}
        self._cache: dict[tuple[str, str], str] = {}

    def _hint(self, name: str) -> dict:
        spec = self.diagram.spec.blocks.get(name)
        raw = spec.params.get("label") if spec is not None else None
        block = self.diagram.blocks[name]
        if raw is None:
            return {}
        if isinstance(raw, (str, int, float)):
            if len(block.outputs) != 1:
                raise DiagramError(f"block '{name}': label: a text names the output of a block "
                                   f"with one output; this one has {len(block.outputs)}",
                                   file=self.diagram.file, line=spec.params.line_of("label"),
                                   block=name, hint="give a mapping, e.g. label: {"
                                   + ", ".join(f"{p.name}: ..." for p in block.outputs[:2]) + "}")
            return {block.outputs[0].name: str(raw)}
        known = [p.name for p in block.outputs] + ["box"]
        if not isinstance(raw, dict) or any(key not in known for key in raw):
            raise DiagramError(f"block '{name}': label: expected a text or a mapping with keys "
                               f"among {', '.join(known)}", file=self.diagram.file,
                               line=spec.params.line_of("label"), block=name,
                               hint="e.g. label: {box: 'Gamma'} or label: mu_tilde")
        return {str(key): str(value) for key, value in raw.items()}

    def _space(self, planner: str) -> str:
        """'task' when the planner's signals reach J^-1, IK, or a Sum or a block of one's own
        (a Function) with an FK input, through blocks that keep the space and Functions."""
        blocks, seen = self.diagram.blocks, set()
        todo = [planner]
        while todo:
            name = todo.pop()
            for wire in self.diagram.wires:
                if wire.source != name or wire.target in seen:
                    continue
                target = blocks[wire.target]
                if target.roles & TASK:
                    return "task"
                own = not target.roles and not target.state_size and target.feedthrough
                if "keeps_space" in target.roles or own:
                    if ("sum" in target.roles or own) and any(
                            "forward_kinematics" in blocks[w.source].roles
                            for w in self.diagram.wires if w.target == wire.target):
                        return "task"
                    seen.add(wire.target)
                    todo.append(wire.target)
        return "joint"

    def box(self, name: str) -> str:
        """The text in the block's box: the YAML hint, the gain's symbol, or `label()`."""
        if "box" in self.hints[name]:
            return _math(self.hints[name]["box"])
        block = self.diagram.blocks[name]
        spec = self.diagram.spec.blocks.get(name)
        raw = spec.params.get("gain") if spec is not None else None
        if "gain" in block.roles and isinstance(raw, str) and re.fullmatch(r"\w+", raw):
            return f"${symbol(raw)}$"
        return block.label()

    def signal(self, block: str, port: str) -> str:
        """The mathtext symbol (without `$`) of output `block.port`."""
        key = (block, port)
        if key not in self._cache:
            self._cache[key] = "\\ldots"  # a loop reaching itself shows as ...
            self._cache[key] = self._derive(block, port)
        return self._cache[key]

    def wire(self, wire) -> str:
        """The label of a wire, as `$...$` mathtext."""
        target = self.diagram.blocks[wire.target]
        if ("robot" in target.roles and wire.source_port not in self.hints[wire.source]
                and "robot" not in self.diagram.blocks[wire.source].roles):
            return "$\\dot{q}$"
        return f"${self.signal(wire.source, wire.source_port)}$"

    def _input(self, block: str, port: str) -> str:
        wire = self.feeds.get((block, port))  # None in a diagram still being drawn
        return "?" if wire is None else self.signal(wire.source, wire.source_port)

    def _derive(self, name: str, port: str) -> str:
        if port in self.hints[name]:
            return _math(self.hints[name][port])[1:-1]
        block = self.diagram.blocks[name]
        roles = block.roles
        if "planner" in roles and port in ("pos", "vel", "acc"):
            base = "\\mu" if self.space[name] == "task" else "q"
            return {"pos": f"{base}_d", "vel": f"\\dot{{{base}}}_d", "acc": f"\\ddot{{{base}}}_d"}[port]
        if port in block.symbols:
            return block.symbols[port]
        if "hold" in roles:  # a held copy of the signal is that signal, sampled
            return self._input(name, "in")
        if "gain" in roles:
            gain, factor = self.box(name).strip("$"), _group(self._input(name, "in"))
            gain = {"1": "", "-1": "-"}.get(gain, gain)  # 1 x is x, -1 x is -x
            spaced = factor.startswith("\\mathrm") and gain not in ("", "-")
            return f"{gain}\\,{factor}" if spaced else f"{gain}{factor}"
        if "integrator" in roles and not (getattr(block, "reset", None) or
                                          getattr(block, "bounds", None)):
            return f"\\int{_group(self._input(name, 'in'))}\\,dt"  # a reset or bound: its name
        if "sum" in roles:
            terms = [self._input(name, p.name) for p in block.inputs]
            if block.signs == "+-" and terms[0] == f"{terms[1]}_d":
                return f"\\tilde{{{terms[1]}}}"
            text = "".join(("" if i == 0 and s == "+" else f" {s} ") + t
                           for i, (s, t) in enumerate(zip(block.signs, terms)))
            if _plain_length(text) <= SHORT:
                return text
        return f"\\mathrm{{{name}}}" if port == "out" else f"\\mathrm{{{name}}}_{{\\mathrm{{{port}}}}}"


def _group(math: str) -> str:
    """`math` as a factor: bracketed when it is a sum."""
    return f"({math})" if (" + " in math or " - " in math) else math


def _math(text: str) -> str:
    """A user's label as mathtext: kept if it has `$`, else names like mu_tilde converted."""
    if "$" in text:
        return text
    match = re.fullmatch(r"([A-Za-z]+)((?:_[A-Za-z0-9]+)*)", text)
    if not match:
        return f"$\\mathrm{{{text}}}$" if re.fullmatch(r"[\w .]+", text) else f"${text}$"
    base, rest = match.group(1), [part for part in match.group(2).split("_") if part]
    math = symbol(base)
    subs = []
    for part in rest:
        if part in ("dot", "ddot", "tilde", "hat", "bar"):
            math = f"\\{part}{{{math}}}"
        else:
            subs.append(part)
    return f"${math}_{{{','.join(subs)}}}$" if subs else f"${math}$"
