#!/usr/bin/env python3
"""The import graph of each crate's source files, and the circles in it.

Every path a file names (`use` trees and inline paths starting at `crate::`, `super::`, `self::`
or a child module's name) is resolved to the file that defines the item, following `pub use`
re-exports to their source, so an import through `lib.rs` counts as an import of the file behind
it. A `mod` declaration is not an import. Prints each crate's circles (files that import, directly
or not, a file that imports them) and exits 1 when there is one; `--edges` prints the graph too.

    python3 .ci/import_graph.py [--edges] [crates/NAME ...]
"""
import re
import sys
from pathlib import Path

IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def strip(text):
    """The code without comments, string and char literals (roughly: enough for paths)."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r'r#*"(?:.|\n)*?"#*', '""', text)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    text = re.sub(r"'(?:\\.|[^'\\])'", "' '", text)
    return re.sub(r"//[^\n]*", "", text)


class Module:
    def __init__(self, path, file, parent):
        self.path, self.file, self.parent = path, file, parent
        self.children = {}
        self.reexports = {}  # name -> absolute path (list) it re-exports
        self.globs = []  # absolute module paths re-exported with `pub use x::*`


def use_trees(code):
    """(is_pub, [(path, name)]) of every `use` statement: `a::{b, c::d as e}` gives (a::b, b) and
    (a::c::d, e)."""
    for m in re.finditer(r"(pub(?:\([^)]*\))?\s+)?\buse\s+([^;]+);", code):
        tree = re.sub(r"\s+as\s+", "@", m.group(2))
        tree = re.sub(r"\s+", "", tree)
        yield bool(m.group(1)), list(expand(tree))


def expand(tree):
    if "{" not in tree:
        path, _, alias = tree.partition("@")
        yield path, alias or path.split("::")[-1]
        return
    i = tree.index("{")
    prefix, inner = tree[:i], tree[i + 1 : -1]
    parts, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    parts.append(cur)
    for part in parts:
        if not part:
            continue
        for sub, name in expand(part):
            if sub == "self":
                yield prefix.rstrip(":"), prefix.rstrip(":").split("::")[-1]
            else:
                yield prefix + sub, name


def scopes(code, extra=()):
    """(inline module path, its own code) of the file and of each inline `mod name { ... }`."""
    outer, pos = [], 0
    for m in re.finditer(r"\bmod\s+(" + IDENT + r")\s*\{", code):
        if m.start() < pos:
            continue
        depth, i = 1, m.end()
        while depth and i < len(code):
            depth += code[i] == "{"
            depth -= code[i] == "}"
            i += 1
        outer.append(code[pos : m.start()])
        yield from scopes(code[m.end() : i - 1], extra + (m.group(1),))
        pos = i
    outer.append(code[pos:])
    yield extra, "".join(outer)


class Scope:
    """A file's inline module, for resolving its relative paths."""

    def __init__(self, mod, extra):
        self.path = mod.path + list(extra)
        self.children = mod.children if not extra else {}


def build(src):
    root = Module([], src / "lib.rs", None)
    todo = [root]
    modules = [root]
    while todo:
        mod = todo.pop()
        code = strip(mod.file.read_text())
        mod.code = code
        base = mod.file.parent if mod.file.name in ("lib.rs", "mod.rs") else mod.file.with_suffix("")
        for m in re.finditer(r"^\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+(" + IDENT + r")\s*;", code, re.M):
            name = m.group(1)
            file = base / f"{name}.rs"
            if not file.exists():
                file = base / name / "mod.rs"
            child = Module(mod.path + [name], file, mod)
            mod.children[name] = child
            modules.append(child)
            todo.append(child)
    return root, modules


def absolute(mod, path):
    """`path` (as written in `mod`) as segments from the crate root, or None if external."""
    segs = [s for s in path.split("::") if s]
    if not segs:
        return None
    out = list(mod.path)
    if segs[0] == "crate":
        out, segs = [], segs[1:]
    elif segs[0] in ("self",):
        segs = segs[1:]
    elif segs[0] == "super":
        while segs and segs[0] == "super":
            out, segs = out[:-1], segs[1:]
    elif segs[0] in mod.children:
        pass
    else:
        return None
    return out + segs


def find(root, segs, seen=0):
    """The module that defines what `segs` names, following re-exports."""
    mod = root
    rest = list(segs)
    while rest and rest[0] in mod.children:
        mod = mod.children[rest.pop(0)]
    if not rest or seen > 20:
        return mod
    name = rest[0]
    if name in mod.reexports:
        if mod.reexports[name] is None:
            return None
        return find(root, mod.reexports[name] + rest[1:], seen + 1)
    for glob in mod.globs:
        target = find(root, glob, seen + 1)
        if target is not None and name in target.children or name in target.reexports or re.search(
            r"\b(?:fn|struct|enum|trait|type|const|static|union|macro_rules!)\s+" + name + r"\b", target.code
        ):
            return find(root, glob + rest, seen + 1)
    return mod


def graph(src):
    root, modules = build(src)
    for mod in modules:
        # (Re-exports of inline modules, a `prelude` say, are not followed: nothing inside
        # the crate imports through them.)
        own = next(code for extra, code in scopes(mod.code) if not extra)
        for is_pub, paths in use_trees(own):
            if not is_pub:
                continue
            for p, name in paths:
                segs = absolute(mod, p)
                if segs is None:
                    mod.reexports[name] = None  # another crate's
                elif segs[-1] == "*":
                    mod.globs.append(segs[:-1])
                else:
                    mod.reexports[name] = segs
    edges = {}
    for mod in modules:
        targets = set()
        for extra, code in scopes(mod.code):
            scope = Scope(mod, extra)
            paths = [p for is_pub, ps in use_trees(code) if not is_pub for p, _ in ps]
            inline = re.sub(r"\buse\s+[^;]+;", " ", code)
            paths += re.findall(r"\b(?:crate|super|self)(?:::" + IDENT + r")+", inline)
            for p in paths:
                segs = absolute(scope, p)
                if segs is None:
                    continue
                if segs[:len(mod.path)] == mod.path and len(segs) > len(mod.path) and segs[len(mod.path)] in extra:
                    continue  # the file's own inline module
                if segs[-1] == "*":
                    segs = segs[:-1]
                target = find(root, segs)
                if target is not None and target.file != mod.file:
                    targets.add(target.file)
        edges[mod.file] = targets
    return edges


def circles(edges):
    """Strongly connected components with more than one file (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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
                out.append(comp)

    sys.setrecursionlimit(10000)
    for v in edges:
        if v not in index:
            visit(v)
    return out


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    show = "--edges" in sys.argv
    crates = [Path(a) for a in args] or sorted(p.parent for p in Path("crates").glob("*/src"))
    bad = 0
    for crate in crates:
        src = crate / "src"
        if not (src / "lib.rs").exists():
            continue
        edges = graph(src)
        if show:
            for f, ts in sorted(edges.items()):
                for t in sorted(ts):
                    print(f"{f.relative_to(src)} -> {t.relative_to(src)}")
        for comp in circles(edges):
            bad += 1
            names = sorted(str(f.relative_to(src)) for f in comp)
            print(f"{crate.name}: circle through {', '.join(names)}")
            comp_set = set(comp)
            for f in sorted(comp):
                for t in sorted(edges[f] & comp_set):
                    print(f"    {f.relative_to(src)} -> {t.relative_to(src)}")
    if bad:
        sys.exit(1)
    print(f"no import circles in {len(crates)} crates")


if __name__ == "__main__":
    main()
