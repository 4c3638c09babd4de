#!/usr/bin/env python3
"""Import circles among the modules of a Rust crate.

    python3 scripts/module_cycles.py crates/models-rail/src [more src dirs...]

For each `src/` directory given, builds the crate's module tree from the
`mod name;` declarations (from lib.rs, else main.rs) and the graph of which
module refers to which, from `use crate::...`, `use super::...`,
`use self::...`, `use child::...` and `crate::a::b` / `super::a` paths in
code, then prints every cycle at two levels:

- file modules (one node per .rs file);
- the crate's top-level modules (a folder and everything in it is one node;
  a top-level file is one node).

Exits with 1 if any cycle is found, 0 otherwise (2 on a usage error).

A reference is an edge from the module that holds it to the module that
*defines* the item: re-exports (`pub use`) and imports are followed to the
module that defines the name. A module re-exporting its own descendants
(the usual `mod.rs` facade) is not an edge; re-exporting anything from
outside its own subtree is. `mod` declarations are not edges.

Ignored, as far as a few regular expressions allow: comments (doc comments
and their examples included), string and character literals, and items
under `#[cfg(test)]` (test modules, inline or in their own file). Paths
into other crates (`std::`, `models_rail::` ...) are not followed. Macros
and `#[path]` attributes are not understood.

Python 3 standard library only.
"""

import os
import re
import sys

MAX_FOLLOW = 16  # re-export hops followed for one path


def clean(text):
    """Comments and string/char literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)

    def blank(s):
        return "".join(c if c == "\n" else " " for c in s)

    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(blank(text[i:j]))
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(blank(text[i:j]))
            i = j
        else:
            m = re.match(r'b?r(#*)"', text[i:i + 80])
            prev = text[i - 1] if i else " "
            if m and not (prev.isalnum() or prev == "_"):
                close = '"' + m.group(1)
                j = text.find(close, i + m.end())
                j = n if j < 0 else j + len(close)
                out.append(blank(text[i:j]))
                i = j
            elif c == '"' or (c == "b" and text.startswith('b"', i)
                              and not (prev.isalnum() or prev == "_")):
                j = i + (2 if c == "b" else 1)
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                j = min(j + 1, n)
                out.append(blank(text[i:j]))
                i = j
            elif c == "'":
                # A char literal ('x', '\n', '\u{..}'), else a lifetime.
                if i + 1 < n and text[i + 1] == "\\":
                    j = text.find("'", i + 2)
                    j = n if j < 0 else j + 1
                    out.append(blank(text[i:j]))
                    i = j
                elif i + 2 < n and text[i + 2] == "'":
                    out.append("   ")
                    i += 3
                else:
                    out.append(c)
                    i += 1
            else:
                out.append(c)
                i += 1
    return "".join(out)


def item_end(text, i):
    """End of the item starting at `i`: after its `;` or its `{...}` block."""
    depth, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == ";" and depth == 0:
            return i + 1
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                return i + 1
        i += 1
    return n


def drop_test_items(text):
    """Items under `#[cfg(test)]` blanked out."""
    pat = re.compile(r"#\s*\[\s*cfg\s*\(\s*test\s*\)\s*\]")
    while True:
        m = pat.search(text)
        if not m:
            return text
        end = item_end(text, m.end())
        text = text[:m.start()] + "".join(
            ch if ch == "\n" else " " for ch in text[m.start():end]) + text[end:]


def depth_zero(text):
    """Text with the contents of every `{...}` block blanked out."""
    out, depth = [], 0
    for c in text:
        if c == "}":
            depth -= 1
        out.append(c if depth == 0 or c == "\n" else " ")
        if c == "{":
            depth += 1
    return "".join(out)


TOKEN = re.compile(r"::|[A-Za-z_][A-Za-z0-9_]*|[{},*]")


def parse_use_tree(tokens):
    """`a::{b, c::d as e, f::*}` -> [(segments, name-or-None)]."""
    out = []

    def tree(i, prefix):
        segs = list(prefix)
        while i < len(tokens):
            t = tokens[i]
            if t == "::":
                i += 1
                continue
            if t == "{":
                i += 1
                while i < len(tokens) and tokens[i] != "}":
                    i = tree(i, segs)
                    if i < len(tokens) and tokens[i] == ",":
                        i += 1
                return i + 1
            if t == "*":
                out.append((segs + ["*"], None))
                return i + 1
            if t in (",", "}"):
                return i
            segs.append(t)
            i += 1
            if i < len(tokens) and tokens[i] == "::":
                continue
            name = segs[-1]
            if name == "self":
                segs = segs[:-1]
                name = segs[-1] if segs else None
            if i + 1 < len(tokens) and tokens[i] == "as":
                name = tokens[i + 1]
                i += 2
            out.append((segs, None if name == "_" else name))
            return i
        return i

    tree(0, [])
    return out


class Module:
    def __init__(self, path, file):
        self.path = path  # tuple of names, () for the crate root
        self.file = file
        self.children = {}
        self.uses = []  # (segments, name, is_reexport, line)
        self.code_paths = []  # (segments, line)
        self.raw_aliases = {}  # name -> segments as written


USE = re.compile(
    r"(?<![A-Za-z0-9_])(pub(?:\s*\([^)]*\))?\s+)?use\s+([^;]*);")
MOD = re.compile(
    r"(?<![A-Za-z0-9_])(?:pub(?:\s*\([^)]*\))?\s+)?mod\s+([A-Za-z_][A-Za-z0-9_]*)\s*;")
PATH = re.compile(
    r"(?<![A-Za-z0-9_:])([a-z_][A-Za-z0-9_]*)((?:\s*::\s*[A-Za-z_][A-Za-z0-9_]*)+)")


def line_of(text, pos):
    return text.count("\n", 0, pos) + 1


def load(path, file, modules):
    with open(file, encoding="utf-8") as f:
        raw = f.read()
    text = drop_test_items(clean(raw))
    mod = Module(path, file)
    modules[path] = mod
    top = depth_zero(text)

    # Child file modules.
    base = os.path.dirname(file)
    stem = os.path.splitext(os.path.basename(file))[0]
    if stem not in ("lib", "main", "mod"):
        base = os.path.join(base, stem)
    for m in MOD.finditer(top):
        name = m.group(1)
        for cand in (os.path.join(base, name + ".rs"),
                     os.path.join(base, name, "mod.rs")):
            if os.path.isfile(cand):
                mod.children[name] = load(path + (name,), cand, modules)
                break

    # use statements (anywhere in the file: inside functions too).
    spans = []
    for m in USE.finditer(text):
        spans.append((m.start(), m.end()))
        reexport = m.group(1) is not None
        line = line_of(text, m.start())
        for segs, name in parse_use_tree(TOKEN.findall(m.group(2))):
            if not segs:
                continue
            mod.uses.append((segs, name, reexport, line))
            if name and segs[-1] != "*":
                mod.raw_aliases.setdefault(name, segs)

    # Other paths in code (use statements blanked out).
    rest = list(text)
    for a, b in spans:
        rest[a:b] = [" "] * (b - a)
    rest = "".join(rest)
    for m in PATH.finditer(rest):
        segs = [m.group(1)] + [s.strip() for s in m.group(2).split("::")[1:]]
        mod.code_paths.append((segs, line_of(rest, m.start())))
    return mod


class Crate:
    def __init__(self, src):
        for root in ("lib.rs", "main.rs"):
            f = os.path.join(src, root)
            if os.path.isfile(f):
                break
        else:
            raise SystemExit(f"{src}: no lib.rs or main.rs")
        self.src = src
        self.modules = {}
        self.root = load((), f, self.modules)

    def absolute(self, mod, segs, seen=()):
        """Segments as written in `mod` -> absolute segments, or None if
        the path leaves the crate."""
        first = segs[0]
        if first == "crate":
            return list(segs[1:])
        if first == "self":
            return list(mod.path) + list(segs[1:])
        if first == "super":
            base = list(mod.path)
            i = 0
            while i < len(segs) and segs[i] == "super":
                base = base[:-1]
                i += 1
            return base + list(segs[i:])
        if first in mod.children:
            return list(mod.path) + list(segs)
        if first in mod.raw_aliases and first not in seen:
            target = self.absolute(mod, mod.raw_aliases[first], seen + (first,))
            if target is not None:
                return target + list(segs[1:])
        return None

    def defining_module(self, segs, hops=0):
        """The module that defines the item at absolute `segs`."""
        mod = self.root
        i = 0
        while i < len(segs):
            s = segs[i]
            if s in mod.children:
                mod = mod.children[s]
                i += 1
                continue
            if s in mod.raw_aliases and hops < MAX_FOLLOW:
                target = self.absolute(mod, mod.raw_aliases[s])
                if target is not None:
                    return self.defining_module(target + segs[i + 1:], hops + 1)
            break
        return mod.path

    def edges(self):
        """{(from, to): (file, line)} between file modules."""
        found = {}
        for mod in self.modules.values():
            refs = [(s, line, rx) for s, _, rx, line in mod.uses]
            refs += [(s, line, False) for s, line in mod.code_paths]
            for segs, line, reexport in refs:
                a = self.absolute(mod, segs)
                if a is None:
                    continue
                if a and a[-1] == "*":
                    a = a[:-1]
                to = self.defining_module(a)
                if to == mod.path:
                    continue
                if reexport and to[:len(mod.path)] == mod.path:
                    continue  # a facade re-exporting its own descendants
                found.setdefault((mod.path, to), (mod.file, line))
        return found


def name(path):
    return "crate::" + "::".join(path) if path else "crate"


def strongly_connected(nodes, edges):
    """Tarjan's algorithm; components of more than one node."""
    succ = {n: sorted({b for a, b in edges if a == n}) for n in nodes}
    index, low, stack, on, comps = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return comps, succ


def shortest_cycle(start, comp, succ):
    """A shortest cycle through `start` inside the component."""
    inside = set(comp)
    prev = {start: None}
    queue = [start]
    while queue:
        nxt = []
        for v in queue:
            for w in succ[v]:
                if w == start:
                    path = [v]
                    while prev[path[-1]] is not None:
                        path.append(prev[path[-1]])
                    return list(reversed(path)) + [start]
                if w in inside and w not in prev:
                    prev[w] = v
                    nxt.append(w)
        queue = nxt
    return [start]


def report(title, nodes, edges, label, src):
    comps, succ = strongly_connected(nodes, edges)
    if not comps:
        print(f"  {title}: no cycle")
        return 0
    for comp in comps:
        print(f"  {title}: CYCLE among {', '.join(label(n) for n in comp)}")
        # One shortest cycle through each member, without repeats.
        shown = set()
        for start in comp:
            cyc = shortest_cycle(start, comp, succ)
            key = frozenset(zip(cyc, cyc[1:]))
            if key in shown:
                continue
            shown.add(key)
            print("    " + " -> ".join(label(n) for n in cyc))
            for a, b in zip(cyc, cyc[1:]):
                f, line = edges[(a, b)]
                print(f"      {label(a)} -> {label(b)}: "
                      f"{os.path.relpath(f, src)}:{line}")
    return len(comps)


def check(src):
    crate = Crate(src)
    print(f"{src}: {len(crate.modules)} file modules")
    edges = crate.edges()
    bad = report("file modules", set(crate.modules), edges, name, src)

    def top(path):
        return path[:1]

    folder_edges = {}
    for (a, b), where in sorted(edges.items()):
        ta, tb = top(a), top(b)
        if ta != tb and ta and tb:
            folder_edges.setdefault((ta, tb), where)
    tops = {top(p) for p in crate.modules if p}
    bad += report("top-level modules", tops, folder_edges, name, src)
    return bad


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 2
    bad = 0
    for src in argv[1:]:
        bad += check(src)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
