"""Writes the bad-input corpus: one file per case and ``cases.json`` with each case's command and the
message its one-line error must contain.

Run from the repository root: .venv/bin/python tests/corpus/make_corpus.py

Cases are mutations of valid base files (a log, a model file, a recipe, a controller file) and of
valid command lines: every column, row position and kind of damage a careless or hostile user
produces. The expected text is written here with the mutation (the column, the row, the key), not
copied from the tool's output. ``tests/test_corpus.py`` runs every case.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import scipy.io

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from apt_design.models import paper_sim_fsm  # noqa: E402
from apt_design.lssvm import train_inverse  # noqa: E402
from apt_design.lssvm.inverse_file import inverse_to_dict  # noqa: E402
from apt_design.models.modelfile import fsm_model_to_dict  # noqa: E402
from apt_design.sim import generate_fsm_log  # noqa: E402

N = 300
T = np.arange(N) / 1e4
U = np.sin(2 * np.pi * 50 * T)
Y = 20 * U
CASES: list[dict] = []


def case(cid: str, argv: list, expect: str, **files) -> None:
    """``files``: name -> bytes | str | dict of arrays (npz) | ("mat", dict) written under the case's folder."""
    folder = HERE / "cases" / cid
    folder.mkdir(parents=True)
    for name, content in files.items():
        p = folder / name.replace("__", ".")
        if isinstance(content, bytes):
            p.write_bytes(content)
        elif isinstance(content, str):
            p.write_text(content, encoding="utf-8")
        elif isinstance(content, tuple) and content[0] == "mat":
            scipy.io.savemat(p, content[1])
        else:
            np.savez(p, **content)
    CASES.append({"id": cid, "argv": argv, "expect": expect})


def csv_text(cols: dict, header=None, meta: str = "") -> str:
    names = list(cols) if header is None else header
    rows = zip(*[cols[k] for k in cols])
    return meta + ",".join(names) + "\n" + "".join(",".join(str(v) for v in r) + "\n" for r in rows)


def base_cols():
    return {"t": [repr(float(x)) for x in T], "u": [repr(float(x)) for x in U], "y": [repr(float(x)) for x in Y]}


PREDICT = ["apt-sim", "predict", "{base}/fsm.json", "{case}/log.csv", "-o", "{out}/p.npz"]


def logs_csv():
    for col in ("t", "u", "y"):
        for row in (1, 2, 150, 300):
            for bad, word in (("nan", "NaN value"), ("inf", "inf value"), ("-inf", "inf value"),
                              ("abc", "not a number")):
                c = base_cols()
                c[col][row - 1] = bad
                exp = f"column '{col}': row {row}: {word}" if word != "not a number" else f"row {row}"
                case(f"csv-{col}-{bad.strip('-') + ('neg' if bad.startswith('-') else '')}-row{row}", PREDICT, exp,
                     log__csv=csv_text(c))
    for col in ("t", "u", "y"):
        c = base_cols()
        del c[col]
        case(f"csv-missing-{col}", PREDICT, f"column '{col}': missing", log__csv=csv_text(c))
        c = base_cols()
        case(f"csv-duplicate-{col}", PREDICT, f"column '{col}': duplicate column",
             log__csv=csv_text(c, header=[k if k != ("u" if col == "t" else "t") else col for k in c]))
    for row in (2, 150, 299):
        c = base_cols()
        text = csv_text(c).splitlines()
        text[row] += ",7"
        case(f"csv-ragged-row{row}", PREDICT, f"row {row}: has 4 fields, header has 3", log__csv="\n".join(text) + "\n")
        c = base_cols()
        c["t"][row - 1] = c["t"][row - 2] if row > 1 else c["t"][0]
        case(f"csv-time-repeats-row{row}", PREDICT, f"column 't': row {row}: time does not increase", log__csv=csv_text(c))
        c = base_cols()
        c["t"][row - 1] = repr(float(T[row - 1]) + 0.3e-4)
        case(f"csv-jitter-row{row}", PREDICT, "sampling not uniform", log__csv=csv_text(c))
    case("csv-empty", PREDICT, "log.csv", log__csv="")
    case("csv-header-only", PREDICT, "log.csv", log__csv="t,u,y\n")
    case("csv-one-row", PREDICT, "only 1 samples", log__csv="t,u,y\n0,0,0\n")
    case("csv-not-utf8", PREDICT, "not UTF-8", log__csv=b"t,u,y\n0,\xff,1\n")
    case("csv-binary-garbage", PREDICT, "log.csv", log__csv=bytes(range(256)) * 4)
    for col, unit in (("u", "furlong"), ("y", "parsec"), ("t", "V")):
        case(f"csv-units-{col}-{unit}", PREDICT, "units", log__csv=csv_text(base_cols(), meta=f"# units: {col}={unit}\n"))
    case("csv-units-garbage", PREDICT, "units", log__csv=csv_text(base_cols(), meta="# units: ===\n"))
    case("csv-fs-disagrees", PREDICT, "disagrees with t", log__csv=csv_text(base_cols(), meta="# fs: 5000\n"))
    case("csv-fs-not-number", PREDICT, "is not a number", log__csv=csv_text(base_cols(), meta="# fs: fast\n"))
    case("csv-no-input", PREDICT, "missing input column",
         log__csv=csv_text({"t": base_cols()["t"], "y": base_cols()["y"]}))
    case("csv-no-output", PREDICT, "missing output column",
         log__csv=csv_text({"t": base_cols()["t"], "u": base_cols()["u"]}))


NPZ_PREDICT = ["apt-sim", "predict", "{base}/fsm.json", "{case}/log.npz", "-o", "{out}/p.npz"]
MAT_PREDICT = ["apt-sim", "predict", "{base}/fsm.json", "{case}/log.mat", "-o", "{out}/p.npz"]


def logs_npz_mat():
    for col in ("t", "u", "y"):
        for row in (1, 150):
            for bad, word in ((np.nan, "NaN value"), (np.inf, "inf value")):
                cols = {"t": T.copy(), "u": U.copy(), "y": Y.copy()}
                cols[col][row - 1] = bad
                tag = "nan" if np.isnan(bad) else "inf"
                case(f"npz-{col}-{tag}-row{row}", NPZ_PREDICT, f"column '{col}': row {row}: {word}", log__npz=cols)
                case(f"mat-{col}-{tag}-row{row}", MAT_PREDICT, f"column '{col}': row {row}: {word}",
                     log__mat=("mat", cols))
        cols = {"t": T, "u": U, "y": Y}
        short = dict(cols, **{col: cols[col][:-5]})
        case(f"npz-short-{col}", NPZ_PREDICT, "samples but", log__npz=short)
        case(f"mat-short-{col}", MAT_PREDICT, "samples but", log__mat=("mat", short))
        miss = {k: v for k, v in cols.items() if k != col}
        case(f"npz-missing-{col}", NPZ_PREDICT, f"column '{col}': missing", log__npz=miss)
        case(f"mat-missing-{col}", MAT_PREDICT, f"column '{col}': missing", log__mat=("mat", miss))
    case("npz-object-array", NPZ_PREDICT, "cannot be read without pickle",
         log__npz={"t": T, "u": np.array([object()] * N, dtype=object), "y": Y})
    case("npz-2d-column", NPZ_PREDICT, "column 'u': must be one-dimensional", log__npz={"t": T, "u": np.ones((N, 2)), "y": Y})
    case("npz-strings", NPZ_PREDICT, "column 'u': is not numeric", log__npz={"t": T, "u": np.array(["a"] * N), "y": Y})
    case("npz-not-a-zip", NPZ_PREDICT, "not a readable NPZ file", log__npz=b"PK\x03\x04garbage")
    case("npz-complex", NPZ_PREDICT, "column 'u': is complex", log__npz={"t": T, "u": U + 1j, "y": Y})
    case("npz-complex-y", NPZ_PREDICT, "column 'y': is complex", log__npz={"t": T, "u": U, "y": Y + 0j})
    case("mat-complex-u", MAT_PREDICT, "column 'u': is complex", log__mat=("mat", {"t": T, "u": U + 1j, "y": Y}))
    case("mat-3d", MAT_PREDICT, "column 'u'", log__mat=("mat", {"t": T, "u": np.ones((N, 2, 2)), "y": Y}))
    case("mat-matrix-other", MAT_PREDICT, "column 'q': must be a vector",
         log__mat=("mat", {"t": T, "u": U, "y": Y, "q": np.ones((N, 3))}))
    case("mat-ts-negative", MAT_PREDICT, "column 'Ts': sample time", log__mat=("mat", {"u": U, "y": Y, "Ts": -1e-4}))
    case("mat-ts-zero", MAT_PREDICT, "column 'Ts': sample time", log__mat=("mat", {"u": U, "y": Y, "Ts": 0.0}))
    case("mat-ts-disagrees", MAT_PREDICT, "disagrees with t", log__mat=("mat", {"t": T, "u": U, "y": Y, "Ts": 2e-4}))
    case("mat-struct-array", MAT_PREDICT, "struct array",
         log__mat=("mat", {"d": np.array([({"u": U},), ({"u": U},)], dtype=[("x", object)]).view(np.recarray)}))
    case("mat-hdf5", MAT_PREDICT, "log.mat", log__mat=b"\x89HDF\r\n\x1a\n" + bytes(600))
    case("mat-garbage", MAT_PREDICT, "not a readable MAT file", log__mat=b"MATLAB 5.0 garbage" + bytes(200))
    case("mat-no-time", MAT_PREDICT, "column 't': missing", log__mat=("mat", {"u": U, "y": Y}))


MODEL_PREDICT = ["apt-sim", "predict", "{case}/fsm.json", "{base}/log.csv", "-o", "{out}/p.npz"]


def models():
    good = fsm_model_to_dict(paper_sim_fsm())
    lin = good["linear"]

    def m(cid, expect, mutate=None, text=None):
        d = json.loads(json.dumps(good))
        if mutate:
            mutate(d)
        case(f"model-{cid}", MODEL_PREDICT, expect, fsm__json=text if text is not None else json.dumps(d))

    for k in ("schema", "linear", "inputs", "outputs", "units", "hysteresis"):
        m(f"missing-{k}", f"{k}: missing required key", lambda d, k=k: d.pop(k))
    m("schema-wrong", "schema", lambda d: d.update(schema="apt-design/other/9"))
    for k in ("A", "B", "C", "D"):
        m(f"missing-{k}", f"linear.{k}" if k else k, lambda d, k=k: d["linear"].pop(k))
        m(f"{k}-string", f"linear.{k}", lambda d, k=k: d["linear"].update({k: "abc"}))
        m(f"{k}-ragged", f"linear.{k}", lambda d, k=k: d["linear"].update({k: [[1.0], [1.0, 2.0]]}))
        m(f"{k}-true", f"linear.{k}: holds true/false", lambda d, k=k: d["linear"].update({k: [[True] * len(lin[k][0])] * len(lin[k])}))
        m(f"{k}-nan", f"linear.{k}", lambda d, k=k: d["linear"][k][0].__setitem__(0, float("nan")))
    m("A-not-square", "linear.A", lambda d: d["linear"].update(A=[r[:-1] for r in lin["A"]]))
    m("B-wrong-rows", "linear.B", lambda d: d["linear"].update(B=lin["B"][:-1]))
    m("C-wrong-cols", "linear.C", lambda d: d["linear"].update(C=[r[:-1] for r in lin["C"]]))
    m("D-wrong-shape", "linear.D", lambda d: d["linear"].update(D=[[0.0, 0.0]]))
    for k in ("d", "alpha", "beta", "gamma"):
        m(f"hyst-missing-{k}", k, lambda d, k=k: d["hysteresis"][0].pop(k))
        m(f"hyst-{k}-string", k, lambda d, k=k: d["hysteresis"][0].update({k: "x"}))
        m(f"hyst-{k}-true", f"hysteresis[0].{k}: is not a finite number", lambda d, k=k: d["hysteresis"][0].update({k: True}))
    for n in (0, -1.5, "2", True, None):
        m(f"hyst-n-{str(n).lower()}", "hysteresis[0].n: exponent", lambda d, n=n: d["hysteresis"][0].update(n=n))
    m("hyst-not-list", "hysteresis", lambda d: d.update(hysteresis={"d": 1}))
    m("hyst-too-many", "hysteresis", lambda d: d.update(hysteresis=d["hysteresis"] * 2))
    m("inputs-mismatch", "inputs", lambda d: d.update(inputs=["u1", "u2"]))
    m("discrete-time", "linear.dt: unknown key 'dt' (the linear part is continuous time", lambda d: d["linear"].update(dt=1e-4))
    m("fit-string", "fit: has the wrong type", lambda d: d.update(fit="best"))
    m("provenance-number", "provenance: has the wrong type", lambda d: d.update(provenance=3))
    m("normalisation-list", "normalisation: has the wrong type", lambda d: d.update(normalisation=[1]))
    m("inputs-string", "inputs: has the wrong type", lambda d: d.update(inputs="u"))
    m("units-list", "units: has the wrong type", lambda d: d.update(units=["s"]))
    m("hyst-model-unknown", "unknown hysteresis model 'preisach'", lambda d: d["hysteresis"][0].update(model="preisach"))
    m("top-level-list", "not a list", text="[1, 2, 3]")
    m("deeply-nested", "nested too deeply", text="[" * 50000 + "]" * 50000)
    m("truncated", "fsm.json", text=json.dumps(good)[:-40])
    m("empty", "fsm.json", text="")
    case("model-not-utf8", MODEL_PREDICT, "not UTF-8", fsm__json=b'{"schema": "\xe9"}')
    m("number", "fsm.json", text="42")


RECIPE = """name: corpus
fs: 10000
stages:
  model:
    kind: fsm-model
    source: paper-fsm
  pi:
    kind: synth-pi
    model: model
    options: {method: given, kp: 0.0052, ki: 23.0}
  header:
    kind: export
    artefact: pi
  sim:
    kind: simulate
    model: model
    controller: pi
  report:
    kind: report
    simulations: [sim]
"""
RUN_CHECK = ["apt-run", "{case}/r.yaml", "--check"]


def recipes():
    def r(cid, expect, text):
        case(f"recipe-{cid}", RUN_CHECK, expect, r__yaml=text)

    r("unknown-top-key", "colour: row 2: unknown key 'colour'", RECIPE.replace("fs: 10000\n", "colour: red\nfs: 10000\n"))
    for fs in ("0", "-1", "yes", "abc", ".nan", ".inf", "[1]"):
        r(f"fs-{fs.strip('.[]') or 'list'}", "fs: row 2: fs must be a positive number", RECIPE.replace("fs: 10000", f"fs: {fs}"))
    for name in ("../x", "/abs", "a b", "1x", "x.y", "$x", "x/y", "ok\\x"):
        safe = name.replace("/", "slash").replace(".", "dot").replace(" ", "space").replace("$", "dollar")
        safe = safe.replace("\\", "bslash")
        r(f"stage-name-{safe}", "is not an identifier", RECIPE.replace("  header:", f"  '{name}':"))
    for name in ("manifest",):
        r(f"stage-name-{name}", "is reserved", RECIPE.replace("  header:", f"  {name}:"))
    r("stage-named-report-not-report", "is reserved", RECIPE.replace("  header:", "  report2:").replace(
        "  report:\n    kind: report\n    simulations: [sim]\n", "") .replace("  report2:", "  report:"))
    r("duplicate-stage", "key 'pi' given twice", RECIPE + "  pi:\n    kind: synth-pi\n    model: model\n")
    r("duplicate-top-key", "key 'name' given twice", "name: a\nname: b\n" + RECIPE.split("\n", 1)[1])
    r("alias-bomb", "aliases", "a: &a [x, x]\n" + "".join(f"{c}: &{c} [*{p}, *{p}]\n" for p, c in zip("abcdefghijklmnopqrstuvwxy", "bcdefghijklmnopqrstuvwxyz")) + RECIPE)
    r("python-tag", "r.yaml", "name: !!python/object/apply:os.system ['true']\n" + RECIPE.split("\n", 1)[1])
    r("invalid-yaml", "invalid YAML", RECIPE + "  x: [unclosed\n")
    r("not-a-mapping", "a recipe is a mapping", "- a\n- b\n")
    r("stages-empty", "stages must be a non-empty mapping", "name: x\nfs: 1000\nstages: {}\n")
    r("stages-list", "stages must be a non-empty mapping", "name: x\nstages: [a, b]\n")
    r("stage-not-mapping", "a stage is a mapping with a kind", RECIPE.replace("  header:\n    kind: export\n    artefact: pi\n",
                                                                              "  header: 3\n"))
    r("stage-no-kind", "a stage is a mapping with a kind", RECIPE.replace("    kind: export\n", ""))
    r("unknown-kind", "unknown kind 'fly'", RECIPE.replace("kind: export", "kind: fly"))
    kinds_keys = {"fsm-model": "source", "synth-pi": "model", "export": "artefact", "simulate": "controller",
                  "report": "simulations"}
    for kind, key in kinds_keys.items():
        r(f"unknown-key-{kind}", f"unknown key 'colour' for a {kind} stage",
          RECIPE.replace(f"    kind: {kind}\n", f"    kind: {kind}\n    colour: red\n", 1))
    r("missing-required-artefact", "a export stage needs 'artefact'", RECIPE.replace("    artefact: pi\n", ""))
    r("missing-required-model", "a simulate stage needs 'model'",
      RECIPE.replace("  sim:\n    kind: simulate\n    model: model\n", "  sim:\n    kind: simulate\n"))
    r("options-not-mapping", "options must be a mapping", RECIPE.replace("options: {method: given, kp: 0.0052, ki: 23.0}",
                                                                         "options: [1, 2]"))
    r("reference-later", "'sim' is not an earlier stage", RECIPE.replace("    artefact: pi\n", "    artefact: sim\n"))
    r("reference-unknown", "'nope' is not an earlier stage", RECIPE.replace("    artefact: pi\n", "    artefact: nope\n"))
    r("reference-self", "'pi' is not an earlier stage", RECIPE.replace("    model: model\n    options", "    model: pi\n    options"))
    r("reference-number", "is not an earlier stage", RECIPE.replace("    artefact: pi\n", "    artefact: 7\n"))
    ident = "  ident:\n    kind: identify-fsm\n    logs: {logs}\n"
    r("logs-missing-file", "log file not found: nope.npz", RECIPE + ident.format(logs="[nope.npz]"))
    r("logs-not-list", "logs must be a list", RECIPE + ident.format(logs="data.npz"))
    r("logs-numbers", "logs must be a list", RECIPE + ident.format(logs="[1, 2]"))
    case("recipe-not-utf8", RUN_CHECK, "not UTF-8", r__yaml=b"name: \xff\n")
    case("recipe-missing", ["apt-run", "{case}/nope.yaml", "--check"], "recipe file not found", keep__txt="")
    r("many-problems", "unknown key 'colour'", RECIPE.replace("fs: 10000\n", "colour: red\nfs: -1\n").replace(
        "kind: export", "kind: fly"))


EXPORT = ["apt-export", "{base}/pi.json", "--fs", "10000", "-o", "{out}/x.h"]


def exports():
    for name, word in (("9bad", "not a C identifier"), ("a b", "not a C identifier"), ("int", "is reserved in C"),
                       ("for", "is reserved in C"), ("x" * 60, "at most 40"), ("abc\n", "not a C identifier"),
                       ("a*/int f(void){return 7;}/*", "not a C identifier"), ("é", "not a C identifier"),
                       ("", "not a C identifier"), ("_Bool", "is reserved in C"),
                       ("__x", "is reserved in C"), ("while", "is reserved in C"), ("x" * 41, "at most 40"), ("a-b", "not a C identifier")):
        safe = "".join(ch if ch.isalnum() else "_" for ch in name)[:20] or "empty"
        case(f"export-name-{safe}-{len(CASES)}", EXPORT + ["--name", name], word, keep__txt="")
    for opt, val, word in (("--umin", "nan", "--umin"), ("--umax", "nan", "--umax"), ("--umin", "1", "--umin"),
                           ("--pole-tol", "nan", "--pole-tol"), ("--pole-tol", "-1", "--pole-tol"),
                           ("--pole-tol", "0", "--pole-tol"), ("--fs", "0", "--fs"), ("--fs", "-5", "--fs"),
                           ("--fs", "nan", "--fs"), ("--fs", "inf", "--fs"), ("--accept-error", "-1", "--accept-error"),
                           ("--accept-error", "nan", "--accept-error"), ("--format", "xml", "--format"),
                           ("--precision", "half", "--precision"), ("--method", "euler", "--method"),
                           ("--realization", "tree", "realization"), ("--fs", "fast", "--fs")):
        argv = [a for a in EXPORT]
        if opt == "--fs":
            argv[argv.index("--fs") + 1] = val
        else:
            argv += [opt, val]
        if opt == "--umin" and val == "1":
            argv += ["--umax", "0"]
        case(f"export-{opt.strip('-')}-{val.replace('.', '_')}-{len(CASES)}", argv, word, keep__txt="")
    case("export-overwrites-input", ["apt-export", "{case}/k.json", "--fs", "10000", "-o", "{case}/k.json"],
         "would overwrite this input", k__json=json.dumps({"schema": "apt-design/controller/1", "kind": "pi",
                                                           "kp": 1.0, "ki": 1.0}))
    good = {"schema": "apt-design/controller/1", "kind": "custom", "A": [[-100.0]], "B": [[1.0]], "C": [[50.0]],
            "D": [[0.5]]}
    CTRL = ["apt-export", "{case}/k.json", "--fs", "10000", "-o", "{out}/k.h"]
    for k in ("A", "B", "C", "D"):
        for bad, word in (("x", k), ([[1.0, 2.0]], k), ([[float("nan")]], k), ([[True]], k)):
            d = dict(good, **{k: bad})
            case(f"ctrl-{k}-{type(bad).__name__}-{len(CASES)}", CTRL, word, k__json=json.dumps(d))
    for k in ("kp", "ki"):
        for bad in ("x", float("nan"), True, None):
            d = {"schema": "apt-design/controller/1", "kind": "pi", "kp": 1.0, "ki": 1.0, k: bad}
            case(f"ctrl-pi-{k}-{str(bad).lower()}-{len(CASES)}", CTRL, k, k__json=json.dumps(d))
    case("ctrl-no-schema", CTRL, "neither a controller", k__json=json.dumps({"A": [[1.0]]}))
    case("ctrl-list", CTRL, "not a list", k__json="[1]")
    case("ctrl-missing", ["apt-export", "{case}/nope.json", "--fs", "10000", "-o", "{out}/k.h"], "nope.json", keep__txt="")
    case("ctrl-is-a-model", ["apt-export", "{base}/fsm.json", "--fs", "10000", "-o", "{out}/k.h"],
         "neither a controller", keep__txt="")


def probes():
    """The hostile-input probes not covered by a mutation above."""
    big = base_cols()
    big["y"] = [repr(1e306)] * N
    case("csv-units-overflow", PREDICT, "inf", log__csv=csv_text(big, meta="# units: y=mrad\n"))
    case("predict-onto-its-log", ["apt-sim", "predict", "{base}/fsm.json", "{case}/log.csv", "-o", "{case}/log.csv"],
         "would overwrite this input", log__csv=csv_text(base_cols()))
    case("predict-onto-its-model", ["apt-sim", "predict", "{case}/fsm.json", "{base}/log.csv", "-o", "{case}/fsm.json"],
         "would overwrite this input", fsm__json=(HERE / "base" / "fsm.json").read_text())
    for out, word in (("/", "the root or the home folder"), ("", "the output folder is empty"),
                      ("~", "the root or the home folder")):
        case(f"run-out-{ {'/': 'root', '': 'empty', '~': 'home'}[out] }", ["apt-run", "{case}/r.yaml", "--out", out],
             word, r__yaml=RECIPE)
    case("run-no-out", ["apt-run", "{case}/r.yaml"], "--out DIR is required", r__yaml=RECIPE)
    for opt, val in (("--voltage-limit", "-5"), ("--voltage-limit", "nan"), ("--current-limit", "0"),
                     ("--rate-limit", "-1"), ("--separation", "1")):
        case(f"cascade-{opt.strip('-')}-{val}", ["apt-synth", "cascade", "paper-gimbal", "-o", "{out}/c.json", opt, val],
             opt.strip("-").split("-")[0], keep__txt="")
    case("synth-pi-given-without-gains", ["apt-synth", "pi", "paper-fsm", "--method", "given", "-o", "{out}/p.json"],
         "method given needs kp and ki", keep__txt="")
    case("synth-pi-unknown-plant", ["apt-synth", "pi", "moon-fsm", "-o", "{out}/p.json"], "moon-fsm", keep__txt="")


def hazards():
    """Probes of what a command must never do: replace an input, write a header that fails or diverges,
    allocate without limit, pass --check and then fail, return a silently wrong result."""
    model = (HERE / "base" / "fsm.json").read_text()
    pi = json.dumps({"schema": "apt-design/controller/1", "kind": "pi", "kp": 0.0052, "ki": 23.0})
    given = ["--method", "given", "--kp", "0.0052", "--ki", "23"]
    # data loss: an output onto an input, onto another output, onto a folder; a run folder that holds inputs
    case("out-pi-onto-its-model", ["apt-synth", "pi", "{case}/m.json", *given, "-o", "{case}/m.json"],
         "would overwrite this input", m__json=model)
    case("out-inverse-onto-its-model", ["apt-identify", "inverse", "{case}/m.json", "{base}/log.csv", "-o",
                                        "{case}/m.json"], "would overwrite this input", m__json=model)
    case("out-composite-onto-its-controller", ["apt-synth", "composite", "{case}/m.json", "-k", "{case}/pi.json", "-o",
                                               "{case}/pi.json"], "would overwrite this input", m__json=model,
         pi__json=pi)
    case("out-pi-onto-its-own-figure", ["apt-synth", "pi", "paper-fsm", *given, "-o", "{out}/k.png"],
         "the loop figure and the output are one file", keep__txt="")
    case("out-onto-a-folder", ["apt-synth", "pi", "paper-fsm", *given, "-o", "{case}"], "is a folder", keep__txt="")
    case("out-run-folder-holds-its-inputs", ["apt-run", "{case}/r.yaml", "--out", "{case}"],
         "the output folder holds the recipe's input", log__csv=csv_text(base_cols()),
         r__yaml=RECIPE + "  ident:\n    kind: identify-fsm\n    logs: [log.csv]\n")
    # exported C: always valid, never diverging, never from an unstable or discrete controller
    lti = {"schema": "apt-design/controller/1", "kind": "custom", "A": [[-100.0]], "B": [[1.0]], "C": [[50.0]],
           "D": [[0.5]]}
    exp = ["apt-export", "{case}/k.json", "--fs", "10000", "-o", "{out}/k.h"]
    case("export-float-overflow", exp + ["--precision", "float"], "overflows a float",
         k__json=json.dumps(dict(lti, C=[[1e39]], D=[[1e39]])))
    case("export-pi-limits-overflow-float", exp + ["--precision", "float", "--umin", "-1e308", "--umax", "1e308"],
         "overflows a float", k__json=pi)
    case("export-antiwindup-diverges", ["apt-export", "{case}/k.json", "--fs", "1000", "-o", "{out}/k.h", "--umin",
                                        "-1", "--umax", "1"], "anti-windup gain",
         k__json=json.dumps({"schema": "apt-design/controller/1", "kind": "pi", "kp": 1e-4, "ki": 10.0}))
    case("export-unstable-controller", exp, "the controller is unstable", k__json=json.dumps(dict(lti, A=[[100.0]])))
    case("export-discrete-controller-file", exp, "dt = 0.0001", k__json=json.dumps(dict(lti, dt=1e-4)))
    inv = json.loads((HERE / "base" / "inverse.json").read_text())
    case("export-lssvm-lag-huge", ["apt-export", "{case}/inv.json", "--fs", "10000", "-o", "{out}/ff.h"], "lag = ",
         inv__json=json.dumps(dict(inv, lag=10 ** 12)))
    case("export-format-contradicts-suffix", ["apt-export", "{base}/pi.json", "--fs", "10000", "--format", "c", "-o",
                                              "{out}/k.json"], "--format c but the output k.json", keep__txt="")
    for name, word in (("FSM", "upper-case"), ("fsm__mu", "double underscore"), ("fsm_", "ends with one")):
        case(f"export-name-clash-{name.lower().replace('_', 'u')}", EXPORT + ["--name", name], word, keep__txt="")
    # sizes checked before allocation
    case("limit-generate-duration", ["apt-sim", "generate", "paper-fsm", "-e", "chirp", "--duration", "1e9", "-o",
                                     "{out}/g.npz"], "over the limit", keep__txt="")
    case("limit-predict-oversample", ["apt-sim", "predict", "{base}/fsm.json", "{base}/log.csv", "--oversample",
                                      "100000000", "-o", "{out}/p.npz"], "over the limit", keep__txt="")
    case("limit-npz-declared-rows", PREDICT[:3] + ["{case}/log.npz", "-o", "{out}/p.npz"], "declares 1e+10 values",
         log__npz=huge_npz())
    case("limit-recipe-nesting", RUN_CHECK, "nested too deeply", r__yaml="name: x\nstages: " + "[" * 5000 + "]" * 5000)
    case("limit-generate-amplitude-nan", ["apt-sim", "generate", "paper-fsm", "-e", "sine", "--amplitude", "nan", "-o",
                                          "{out}/g.npz"], "--amplitude", keep__txt="")
    # what --check passes, the run accepts
    hdr = "  header:\n    kind: export\n    artefact: pi\n"
    for cid, opts, word in (("export-name-keyword", "{name: int}", "is reserved in C"),
                            ("export-limits-order", "{umin: 1.0, umax: -1.0}", "not in order"),
                            ("export-format-unknown", "{format: xml}", "is not one of")):
        case(f"check-{cid}", RUN_CHECK, word, r__yaml=RECIPE.replace(hdr, hdr + f"    options: {opts}\n"))
    case("check-export-artefact-of-the-wrong-kind", RUN_CHECK, "'model' is a fsm-model stage",
         r__yaml=RECIPE.replace("    artefact: pi\n", "    artefact: model\n"))
    case("check-simulate-controller-of-the-wrong-kind", RUN_CHECK, "'model' is a fsm-model stage",
         r__yaml=RECIPE.replace("    model: model\n    controller: pi\n", "    model: model\n    controller: model\n"))
    case("check-log-that-is-not-a-log", RUN_CHECK, "is not a log",
         r__yaml=RECIPE + "  ident:\n    kind: identify-fsm\n    logs: [/etc/passwd]\n")
    case("check-simulate-duration-over-the-limit", RUN_CHECK, "over the limit",
         r__yaml=RECIPE.replace("    controller: pi\n", "    controller: pi\n    options: {duration: 1.0e+6}\n"))
    terminal = ("  gm:\n    kind: identify-gimbal\n    logs: [log.csv]\n  cascade:\n    kind: synth-cascade\n"
                "    model: gm\n  term:\n    kind: simulate-terminal\n    model: model\n    controller: pi\n"
                "    cascade: cascade\n    options: {n_fsm: two}\n")
    case("check-terminal-n-fsm-of-the-wrong-type", RUN_CHECK, "n_fsm", r__yaml=RECIPE + terminal,
         log__csv=csv_text(base_cols()))
    # results that were silently wrong
    case("silent-hinf-fs-zero", ["apt-synth", "hinf", "paper-fsm", "--fs", "0", "-o", "{out}/h.json"], "--fs",
         keep__txt="")
    case("silent-pi-gains-without-given", ["apt-synth", "pi", "paper-fsm", "--kp", "0.005", "--ki", "23", "-o",
                                           "{out}/p.json"], "--method given", keep__txt="")
    case("silent-mu-max-iter-zero", ["apt-synth", "mu", "paper-fsm", "--max-iter", "0", "-o", "{out}/m.json"],
         "--max-iter", keep__txt="")
    huge = json.loads(model)
    huge["linear"].update(A=[[-1e300]], B=[[1e300]], C=[[30.0]], D=[[0.0]])
    case("silent-predict-overflows", ["apt-sim", "predict", "{case}/m.json", "{base}/log.csv", "-o", "{out}/p.npz"],
         "the simulation overflows", m__json=json.dumps(huge))
    # poorly handled before: strict weights and controller files, option names, no file content echoed
    hinf = ["apt-synth", "hinf", "paper-fsm", "--weights", "{case}/w.yaml", "-o", "{out}/h.json"]
    for cid, text, word in (("duplicate-key", "w1: 1\nw1: 2\nw2: 0.1\n", "given twice"),
                            ("num-string", "w1: {num: '12', den: [1, 1]}\nw2: 0.1\n", "must be a list of numbers"),
                            ("bool", "w1: true\nw2: 0.1\n", "a weight is a number"),
                            ("nan", "w1: .nan\nw2: 0.1\n", "finite number")):
        case(f"poor-weights-{cid}", hinf, word, w__yaml=text)
    case("poor-weights-not-utf8", hinf, "not UTF-8", w__yaml=b"w1: \xff\nw2: 0.1\n")
    case("poor-ctrl-duplicate-key", CTRL_K, "key 'kp' given twice",
         k__json='{"schema": "apt-design/controller/1", "kind": "pi", "kp": 1.0, "kp": 2.0, "ki": 1.0}')
    ident = ["apt-identify", "fsm", "{base}/log.csv", "-o", "{out}/m.json"]
    for cid, argv, word in (("poles-zero", ident + ["--poles", "0"], "--poles"),
                            ("poles-huge", ident + ["--poles", "99999999999999999999"], "--poles"),
                            ("tau-c-negative", ["apt-synth", "pi", "paper-fsm", "--method", "simc", "--tau-c", "-1",
                                                "-o", "{out}/p.json"], "--tau-c"),
                            ("fs-nan", ["apt-synth", "pi", "paper-fsm", "--fs", "nan", "-o", "{out}/p.json"], "--fs"),
                            ("max-iter-negative", ["apt-synth", "mu", "paper-fsm", "--max-iter", "-1", "-o",
                                                   "{out}/m.json"], "--max-iter")):
        case(f"poor-{cid}", argv, word, keep__txt="")
    case("poor-csv-content-not-echoed", PREDICT, "not a header of column names",
         log__csv="root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n")


CTRL_K = ["apt-export", "{case}/k.json", "--fs", "10000", "-o", "{out}/k.h"]


def huge_npz() -> bytes:
    """An NPZ whose members' NPY headers each claim 1e10 rows (the data are not there)."""
    import io
    import zipfile

    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 10,)})
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for k in "tuy":
            z.writestr(f"{k}.npy", head.getvalue() + b"\0" * 64)
    return buf.getvalue()


def main() -> None:
    shutil.rmtree(HERE / "cases", ignore_errors=True)
    base = HERE / "base"
    shutil.rmtree(base, ignore_errors=True)
    base.mkdir()
    (base / "fsm.json").write_text(json.dumps(fsm_model_to_dict(paper_sim_fsm()), indent=1))
    (base / "log.csv").write_text(csv_text(base_cols()))
    (base / "pi.json").write_text(json.dumps({"schema": "apt-design/controller/1", "kind": "pi", "kp": 0.0052,
                                              "ki": 23.0}))
    (base / "inverse.json").write_text(json.dumps(inverse_to_dict(train_inverse(
        paper_sim_fsm(), [generate_fsm_log(paper_sim_fsm(), "sine", duration=1.0, amplitude=50, freq=2)],
        n_train=200, keep=20, nh=1).inverse), indent=1))
    for gen in (logs_csv, logs_npz_mat, models, recipes, exports, probes, hazards):
        gen()
    ids = [c["id"] for c in CASES]
    assert len(ids) == len(set(ids)), "case ids must be unique"
    (HERE / "cases.json").write_text(json.dumps(CASES, indent=1, ensure_ascii=False) + "\n")
    print(f"{len(CASES)} cases written to {HERE / 'cases'}")


if __name__ == "__main__":
    main()
