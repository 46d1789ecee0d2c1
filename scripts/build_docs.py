#!/usr/bin/env python3
"""Builds the API references (`make docs`): Doxygen for the public C++ headers and Sphinx
for the Python package, and checks that every public class, function and member is
documented.

- C++: doxygen docs/api/Doxyfile over cpp/include/sylva (HTML in OUT/cpp, XML in OUT/xml).
- Python: sphinx-build -W (warnings are errors) with autodoc over every module of the
  `sylva` package the build tree holds (the extension's modules and the pure-Python ones);
  a bound member without a docstring takes its C++ declaration's documentation (from the
  XML), so the documentation is written once, in the header (docs/api/python/conf.py).
- Completeness: every warning is an error. A Doxygen warning (an undocumented member, a
  documentation error), a Sphinx warning (e.g. invalid RST in a docstring) or a public
  Python name with neither a docstring nor a documented C++ counterpart fails the build;
  the counts are printed per module (a pure-Python module is counted under the C++ module
  PYTHON_OWNER gives it, else under its own name), then every finding.

    scripts/build_docs.py [--build build] [--out build/docs]
"""
import argparse
import importlib
import inspect
import json
import os
import pathlib
import pkgutil
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Pure-Python modules that belong to a C++ module's documentation (their owner area): their
# findings are counted under it. Any other pure-Python module sylva.<a>.<b> counts under
# its own name (e.g. "evaluation.cases").
PYTHON_OWNER = {
    "commands.can": "hardware", "commands.localize": "localization", "commands.build_map": "localization",
    "commands.sim": "sim", "simdrive": "sim", "evaluation.arm": "control", "evaluation.balance": "control",
    "evaluation.tracking": "control", "evaluation.localization": "localization",
    "evaluation.map_building": "localization", "commands.convert": "io",
    "commands.plan": "planning", "evaluation.planning": "planning", "planning_plot": "planning",
    "mapping_job": "mapping", "evaluation.mapping": "mapping",
}


# ---- C++ ------------------------------------------------------------------------------------

def run_doxygen(out, version):
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, SYLVA_DOCS_OUT=str(out), SYLVA_VERSION=version)
    if shutil.which("doxygen") is None:
        raise SystemExit("build_docs: doxygen is not installed (Debian package doxygen; make deps)")
    p = subprocess.run(["doxygen", str(ROOT / "docs" / "api" / "Doxyfile")], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("build_docs: doxygen failed ({}):\n{}".format(p.returncode, p.stderr[-3000:]))
    log = out / "doxygen_warnings.log"
    return parse_doxygen_warnings(log.read_text() if log.is_file() else "")


def parse_doxygen_warnings(text):
    """{module: sorted unique warning lines}; a warning without a header path is under ''."""
    per_module = {}
    entry = []

    def flush():
        if entry:
            line = "\n".join(entry)
            m = re.search(r"cpp/include/sylva/([a-z_]+)/", line)
            per_module.setdefault(m.group(1) if m else "", set()).add(line.replace(str(ROOT) + "/", ""))
            entry.clear()

    for line in text.splitlines():
        if re.match(r"^\S.*:\d+: ", line) or line.startswith("warning:") or line.startswith("error:"):
            flush()
        if line.strip():
            entry.append(line.rstrip())
    flush()
    return {k: sorted(v) for k, v in per_module.items()}


def _text(node):
    """Plain text of a Doxygen description element, paragraphs separated by blank lines."""
    if node is None:
        return ""
    paras = []
    for para in node.iter("para"):
        # Nested paras (lists, parameter lists) are reached by iter(); take the top text only.
        t = " ".join("".join(para.itertext()).split())
        if t and t not in paras:
            paras.append(t)
    return "\n\n".join(paras)


def cpp_docs_from_xml(xml_dir):
    """{qualified C++ name: documentation} for every documented compound, member and enum value."""
    docs = {}
    index = xml_dir / "index.xml"
    if not index.is_file():
        return docs
    for compound in ET.parse(index).getroot().iter("compound"):
        if compound.get("kind") not in ("class", "struct", "namespace", "union"):
            continue
        tree = ET.parse(xml_dir / (compound.get("refid") + ".xml")).getroot().find("compounddef")
        cname = tree.findtext("compoundname")
        doc = "\n\n".join(t for t in (_text(tree.find("briefdescription")), _text(tree.find("detaileddescription"))) if t)
        if doc:
            docs[cname] = doc
        for member in tree.iter("memberdef"):
            name = member.findtext("name")
            doc = "\n\n".join(t for t in (_text(member.find("briefdescription")),
                                          _text(member.find("detaileddescription"))) if t)
            if doc:
                docs.setdefault(cname + "::" + name, doc)
            for value in member.iter("enumvalue"):
                vdoc = "\n\n".join(t for t in (_text(value.find("briefdescription")),
                                               _text(value.find("detaileddescription"))) if t)
                if vdoc:
                    docs.setdefault(cname + "::" + name + "::" + value.findtext("name"), vdoc)
    return docs


# ---- Python ---------------------------------------------------------------------------------

_SIGNATURE = re.compile(r"^\s*(\d+\.\s+)?[\w.]+\(.*\)(\s*->\s*.+)?\s*$")


def own_doc(obj, what=None):
    """The object's own documentation, without pybind11's generated signature lines."""
    if isinstance(obj, property):
        obj = obj.fget if obj.__doc__ is None else obj
    doc = getattr(obj, "__doc__", None)
    if not isinstance(doc, str):
        return ""
    lines = [l for l in doc.strip().splitlines()
             if not _SIGNATURE.match(l) and l.strip() != "Overloaded function."]
    text = "\n".join(lines).strip()
    # Documentation inherited from a builtin base (object, the pybind11 base) is not its own.
    if inspect.isclass(obj) and text in (object.__doc__ or "", ):
        return ""
    return text


def _camel(name):
    head, *rest = name.split("_")
    return head + "".join(p[:1].upper() + p[1:] for p in rest)


def cpp_name_candidates(dotted):
    """C++ names a Python object of the extension may mirror: sylva.core.Pose2.yaw_rad ->
    sylva::Pose2::yaw_rad (core is the sylva namespace), sylva.mapping.GridMap.cells_x ->
    sylva::mapping::GridMap::cellsX, ..."""
    parts = dotted.split(".")
    if len(parts) < 3 or parts[0] != "sylva":
        return []
    ns = "sylva" if parts[1] == "core" else "sylva::" + parts[1]
    rest = parts[2:]
    names = ["::".join([ns] + rest)]
    if len(rest) >= 1:
        names.append("::".join([ns] + rest[:-1] + [_camel(rest[-1])]))
        if rest[-1] == "__init__" and len(rest) >= 2:
            names.append("::".join([ns] + rest[:-1] + [rest[-2]]))
    return names


def cpp_doc_for(dotted, cpp_docs):
    for name in cpp_name_candidates(dotted):
        if name in cpp_docs:
            return cpp_docs[name]
    return ""


def python_modules(package="sylva"):
    """Every documented module of the package: the extension's submodules and the pure-Python
    modules, by dotted name."""
    pkg = importlib.import_module(package)
    names = [package]
    ext = importlib.import_module(package + "._sylva")
    names += sorted(package + "." + n for n in dir(ext) if inspect.ismodule(getattr(ext, n)))
    for info in pkgutil.walk_packages(pkg.__path__, package + "."):
        if info.name.split(".")[-1].startswith("_"):
            continue
        names.append(info.name)
    return sorted(set(names))


def _is_extension_module(mod):
    return mod.__name__ != "sylva" and getattr(mod, "__file__", None) is None


def public_members(modname):
    """(dotted name, object) of the module's public classes, functions and class members."""
    mod = importlib.import_module(modname)
    extension = _is_extension_module(mod)
    out = []
    for name, obj in sorted(vars(mod).items()):
        if name.startswith("_") or inspect.ismodule(obj):
            continue
        if not extension and getattr(obj, "__module__", None) != modname:
            continue  # imported from elsewhere
        if not (inspect.isclass(obj) or callable(obj)):
            continue
        dotted = modname + "." + name
        out.append((dotted, obj))
        if inspect.isclass(obj):
            enum_values = {k for k, v in vars(obj).items() if isinstance(v, obj)}
            for mname, member in sorted(vars(obj).items()):
                if mname.startswith("_") or mname in enum_values:
                    continue
                if hasattr(obj, "__members__") and mname in ("name", "value"):
                    continue  # pybind11 enum plumbing
                if isinstance(member, (staticmethod, classmethod)):
                    member = member.__func__
                if isinstance(member, property) or callable(member):
                    out.append((dotted + "." + mname, member))
    return out


def owner_of(modname):
    if modname == "sylva":
        return "core"
    parts = modname.split(".")
    if len(parts) >= 2 and parts[0] == "sylva":
        rest = ".".join(parts[1:])
        if rest in PYTHON_OWNER:
            return PYTHON_OWNER[rest]
        mod = sys.modules.get(modname)
        if mod is not None and _is_extension_module(mod):
            return parts[1]
        return rest
    return modname


def undocumented_python(cpp_docs):
    """{owner: [dotted names without documentation]} over every module."""
    per_owner = {}
    for modname in python_modules():
        mod = importlib.import_module(modname)
        if not (mod.__doc__ or "").strip():
            per_owner.setdefault(owner_of(modname), []).append(modname + " (module docstring)")
        for dotted, obj in public_members(modname):
            if own_doc(obj) or cpp_doc_for(dotted, cpp_docs):
                continue
            per_owner.setdefault(owner_of(modname), []).append(dotted)
    return per_owner


def write_sphinx_sources(src):
    if src.exists():
        shutil.rmtree(src)
    src.mkdir(parents=True)
    index = (ROOT / "docs" / "api" / "python" / "index.rst").read_text()
    mods = python_modules()
    index += "\n.. toctree::\n   :maxdepth: 1\n\n" + "".join("   modules/{}\n".format(m) for m in mods)
    (src / "index.rst").write_text(index)
    (src / "modules").mkdir()
    for m in mods:
        title = "``{}``".format(m)
        (src / "modules" / (m + ".rst")).write_text(
            "{}\n{}\n\n.. automodule:: {}\n".format(title, "=" * len(title), m))


def run_sphinx(out, build, cpp_docs_path):
    src = out / "python_src"
    write_sphinx_sources(src)
    env = dict(os.environ, PYTHONPATH=str(build / "python"), SYLVA_CPP_DOCS=str(cpp_docs_path))
    log = out / "sphinx_warnings.log"
    p = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-b", "html", "-w", str(log),
                        "-c", str(ROOT / "docs" / "api" / "python"), "-d", str(out / "doctrees"),
                        str(src), str(out / "python")], cwd=ROOT, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("build_docs: sphinx-build failed ({}):\n{}".format(p.returncode, p.stderr[-3000:]))
    return parse_sphinx_warnings(log.read_text() if log.is_file() else "")


def parse_sphinx_warnings(text):
    """{owner module: sorted warnings}: a warning names the docstring of sylva.<module>..."""
    per_owner = {}
    for line in text.splitlines():
        if not line.strip():
            continue
        m = re.search(r"docstring of (sylva(?:\.[A-Za-z_][\w]*)*)", line)
        owner = ""
        if m:
            name = m.group(1)
            while name and name not in sys.modules:
                name = name.rpartition(".")[0]
            owner = owner_of(name) if name else ""
        per_owner.setdefault(owner, set()).add(line.replace(str(ROOT) + "/", ""))
    return {k: sorted(v) for k, v in per_owner.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default="build", type=pathlib.Path, help="build tree with python/sylva")
    ap.add_argument("--out", type=pathlib.Path, help="output folder (default BUILD/docs)")
    args = ap.parse_args(argv)
    build = (ROOT / args.build).resolve() if not args.build.is_absolute() else args.build
    out = (args.out or build / "docs").resolve()
    sys.path.insert(0, str(build / "python"))
    import sylva

    cpp_warnings = run_doxygen(out, sylva.__version__)
    cpp_docs = cpp_docs_from_xml(out / "xml")
    cpp_docs_path = out / "cpp_docs.json"
    cpp_docs_path.write_text(json.dumps(cpp_docs, indent=0, sort_keys=True))
    py_missing = undocumented_python(cpp_docs)
    sphinx_warnings = run_sphinx(out, build, cpp_docs_path)

    failures = []
    print("build_docs: C++ reference in {}, Python reference in {}".format(out / "cpp", out / "python"))
    modules = sorted(set(cpp_warnings) | set(py_missing) | set(sphinx_warnings))
    if modules:
        print("warnings and undocumented names per module (each is an error):")
        print("  {:28s} {:>8s} {:>8s} {:>10s}".format("module", "Doxygen", "Sphinx", "Python"))
    else:
        print("build_docs: no warning and no undocumented name")
    for module in modules:
        found = (cpp_warnings.get(module, []), sphinx_warnings.get(module, []),
                 ["python: {} is not documented".format(n) for n in py_missing.get(module, [])])
        print("  {:28s} {:8d} {:8d} {:10d}".format(module or "(no module)", *map(len, found)))
        failures += [w for group in found for w in group]
    if failures:
        print("build_docs: errors:\n" + "\n".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
