"""What the page's canvas is sent of a new drawing: the whole SVG, or a patch of the one it
shows.

Parsing a drawing of 200 blocks (half a megabyte of SVG) and styling its 7000 elements takes
the page a quarter of a second; a gesture changes a few of them and moves many others. So
the server keeps the Drawing (blocksim/present/vector.py) the page shows and sends the
difference: the pieces (one mark each, in the order drawn) matched by key, a piece that
only moved as the attribute values that changed, the others as their SVG text, and the
glyphs the texts use added or taken out. Applied (explorer.js, `patchDrawing`), the page's
SVG is the one the whole text would give, element for element; when most of the drawing
changes, the whole SVG is sent instead.
"""

from __future__ import annotations

from difflib import SequenceMatcher

WHOLE = 0.5  # a patch carrying more than this share of the drawing's pieces as text: send all


def update(shown, drawing) -> dict:
    """The fields of a message that bring the page from the Drawing `shown` (None: nothing
    drawn yet, or not known) to `drawing`: {"svg": text}, {"patch": ...}, or {} when the
    page shows it already."""
    if drawing is None:
        return {"svg": ""}
    if shown is None:
        return {"svg": drawing.text()}
    patch = _patch(shown, drawing)
    if patch is None:
        return {"svg": drawing.text()}
    if not patch["ops"] and not patch["glyphs"] and not patch["drop"] and \
            (shown.width, shown.height) == (drawing.width, drawing.height):
        return {}
    return {"patch": patch}


def _patch(old, new) -> dict | None:
    """The ops that make `old`'s pieces `new`'s, by the index of each piece in `old`:
    ["set", i, [[element, attribute, value], ...]] and ["put", i, j, [svg, ...]] (the pieces
    i to j replaced by these); None when they would carry most of the drawing as text."""
    ops, written, budget = [], 0, WHOLE * len(new.pieces)
    same = [("equal", 0, len(old.keys), 0, len(new.keys))]  # a move: the same pieces, moved
    for tag, i1, i2, j1, j2 in same if old.keys == new.keys else SequenceMatcher(
            None, old.keys, new.keys, autojunk=False).get_opcodes():
        if tag != "equal":
            ops.append(["put", i1, i2, [piece.text() for piece in new.pieces[j1:j2]]])
            written += j2 - j1
        else:
            for i, j in zip(range(i1, i2), range(j1, j2)):
                a, b = old.pieces[i], new.pieces[j]
                if a is b:  # the same mark drawn at the same place (vector.draw keeps them)
                    continue
                if a.static != b.static or a.slots != b.slots:
                    ops.append(["put", i, i + 1, [b.text()]])
                    written += 1
                elif a.values != b.values:
                    ops.append(["set", i, [[*slot, value] for slot, value, was in zip(
                        b.slots, b.values, a.values) if value != was]])
        if written > budget:
            return None
    return {"size": [new.width, new.height], "ops": ops,
            "glyphs": [text for glyph, text in new.glyphs.items() if glyph not in old.glyphs],
            "drop": [glyph for glyph in old.glyphs if glyph not in new.glyphs]}
