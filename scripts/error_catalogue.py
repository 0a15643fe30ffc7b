#!/usr/bin/env python3
"""Every error message in ephc's sources, extracted for docs/errors.md.

    python scripts/error_catalogue.py --write docs/errors.md   # regenerate the generated section
    python scripts/error_catalogue.py                          # list what is found

Sources read: the C++ core and bindings (``InputError``, ``throw_out_of_range``,
``check_value`` / ``check_each``, ``reject`` of a state load, ``py::type_error`` /
``py::value_error``, ``throw_error``), the C ABI's status codes (ephc.h), the
Python package (``raise ...Error(...)`` with a literal message), the MuJoCo
plugin's C sources (python/ephc/mujoco/plugin: the compile errors and runtime
warnings it gives MuJoCo, its model-file and TOML readers' messages) and the
exported user-subroutine file's error codes. A message is its string literals with every
computed part shown as ``…``. tests/test_errors_catalogue.py fails when a message
in the sources has no row in docs/errors.md (run this script with --write, then
check the cause and fix it gives).
"""

import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
BEGIN = "<!-- BEGIN GENERATED: scripts/error_catalogue.py -->"
END = "<!-- END GENERATED -->"

RULES = {"kFinitePositive": "finite and > 0", "kFiniteNonnegative": "finite and >= 0", "kFinite": "finite"}
CPP_CALLS = (
    "InputError",
    "throw_out_of_range",
    "check_value",
    "check_each",
    "reject",
    "py::type_error",
    "py::value_error",
    "py::index_error",
    "throw_error",
    "fail",
)
PY_RAISE = re.compile(
    r"raise (ValueError|TypeError|FileNotFoundError|KeyError|RuntimeError|IndexError|"
    r"NotImplementedError|OSError|SuiteSkipped)\("
)
LITERAL_CPP = re.compile(r'"((?:[^"\\]|\\.)*)"')
LITERAL_PY = re.compile(r'''([rfbRFB]{0,2})("""|'|")((?:\\.|(?!\2).)*?)\2''', re.S)


def _call_text(text, start):
    """The argument text of the call whose '(' is at start (parentheses balanced, strings skipped)."""
    depth, k, quote = 0, start, None
    while k < len(text):
        c = text[k]
        if quote:
            if c == "\\":
                k += 2
                continue
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
            if depth == 0:
                return text[start + 1 : k]
        k += 1
    return text[start + 1 :]


def _top_level_split(args):
    """The call's arguments split at top-level commas (not inside parentheses or strings)."""
    parts, depth, quote, current = [], 0, None, []
    k = 0
    while k < len(args):
        c = args[k]
        if quote:
            current.append(c)
            if c == "\\":
                current.append(args[k + 1])
                k += 2
                continue
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
            current.append(c)
        elif c in "([{":
            depth += 1
            current.append(c)
        elif c in ")]}":
            depth -= 1
            current.append(c)
        elif c == "," and depth == 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(c)
        k += 1
    parts.append("".join(current))
    return parts


def _join(pieces):
    """Literal pieces and computed parts (None) as one message with … for each computed run."""
    out = []
    for piece in pieces:
        if piece is None:
            if not out or out[-1] != "…":
                out.append("…")
        elif piece:
            out.append(piece)
    message = "".join(out).replace("……", "…").strip()
    return re.sub(r"\s+", " ", message)


def _cpp_message(call, args):
    """(parameter, message) of one C++ error site, or None if it has no literal text."""
    literals = [
        (m.start(), m.end(), m.group(1))
        for m in LITERAL_CPP.finditer(args)
        if not re.search(r"(attr|import)\($", args[: m.start()])
    ]
    if call in ("throw_out_of_range", "check_value", "check_each"):
        parts = _top_level_split(args)
        name_literals = LITERAL_CPP.findall(parts[0])
        name = name_literals[0] if name_literals else "…"
        if call != "throw_out_of_range":  # check_*(name, values, predicate, rule)
            parts = parts[:1] + parts[3:] if len(parts) > 3 else parts
        rule_text = parts[-1]
        allowed = next((RULES[k] for k in RULES if re.fullmatch(rf"\s*{k}\s*", rule_text)), None)
        if allowed is None:
            allowed = _cpp_message("InputError", '"", 0, ' + rule_text)
            allowed = allowed[1] if allowed else "…"
        if name_literals and not parts[0].lstrip().startswith('"'):
            name = name + " (or … at step …)" if "name(" in parts[0] else name + "…"
        return name, f"{name}… = … is out of range: must be {allowed}"
    if not literals:
        return None
    pieces, position = [], 0
    skip_first = call in ("InputError", "throw_out_of_range", "check_value", "check_each") and args.lstrip().startswith(
        '"'
    )
    parameter = literals[0][2] if skip_first else ""
    for k, (start, end, value) in enumerate(literals):
        if skip_first and k == 0:
            position = end
            continue
        between = args[position:start]
        if re.search(r"[A-Za-z_(]", between.replace("std::string", "").replace("+", "").replace(",", "")):
            pieces.append(None)
        pieces.append(value.encode().decode("unicode_escape"))
        position = end
    if re.search(r"[A-Za-z_(]", args[position:].replace("std::string", "")):
        pieces.append(None)
    message = _join(pieces)
    if call == "reject":
        message = "state rejected: " + message
    if skip_first and not message:
        return None
    return parameter, message


def cpp_errors():
    rows = []
    files = sorted((ROOT / "cpp").rglob("*.cpp")) + sorted((ROOT / "cpp").rglob("*.h"))
    for path in files:
        text = path.read_text()
        text = re.sub(r"//[^\n]*", "", text)
        for call in CPP_CALLS:
            for m in re.finditer(rf"(?<![\w:]){re.escape(call)}\(", text):
                before = text[max(0, m.start() - 40) : m.start()]
                if re.search(r"(void|\bclass|InputError::|explicit)\s*$", before):
                    continue  # a definition, not a use
                args = _call_text(text, m.end() - 1)
                found = _cpp_message(call, args)
                if found and call == "reject" and path.name != "controller_state.cpp":
                    found = (found[0], found[1][len("state rejected: ") :])  # another file's own reject()
                if found and found[1] and found[1] != "…":
                    rows.append(
                        dict(
                            source=str(path.relative_to(ROOT)),
                            kind=_cpp_kind(call, path),
                            parameter=found[0],
                            message=found[1],
                        )
                    )
    return rows


def _cpp_kind(call, path):
    if call in ("py::type_error",):
        return "TypeError"
    if call in ("py::index_error",):
        return "IndexError"
    if "ephc_c_api" in path.name:
        return "C status + ephc_last_error()"
    if "bindings" in path.parts:
        return "ValueError"
    if path.name == "controller_state.cpp":
        return "ValueError; C: EPHC_ERROR_STATE_MISMATCH (buffer sizes: _BUFFER_TOO_SMALL)"
    return "ValueError (C++ InputError); C: EPHC_ERROR_INVALID_ARGUMENT"


def python_errors():
    rows = []
    for path in sorted((ROOT / "python" / "ephc").rglob("*.py")):
        text = path.read_text()
        for m in PY_RAISE.finditer(text):
            args = _call_text(text, m.end() - 1)
            pieces, position = [], 0
            for lit in LITERAL_PY.finditer(args):
                between = args[position : lit.start()]
                if re.search(r"[A-Za-z_(\[]", between.replace("+", "")):
                    pieces.append(None)
                value = lit.group(3)
                if "f" in lit.group(1).lower():
                    value = re.sub(r"\{[^{}]*(\{[^{}]*\}[^{}]*)*\}", "\0", value)
                    parts = value.split("\0")
                    for k, part in enumerate(parts):
                        if k:
                            pieces.append(None)
                        pieces.append(part)
                else:
                    pieces.append(value)
                position = lit.end()
            if re.search(r"[A-Za-z_(\[]", args[position:]):
                pieces.append(None)
            message = _join(pieces).replace("\\n", " ")
            if message and message != "…":
                rows.append(dict(source=str(path.relative_to(ROOT)), kind=m.group(1), parameter="", message=message))
    return rows


PLUGIN_SOURCES = ROOT / "python" / "ephc" / "mujoco" / "plugin"
C_FORMAT = re.compile(r"%[-+ #0]*(?:\d+|\*)?(?:\.(?:\d+|\*))?(?:hh|h|ll|l|z|j|t|L)?[diouxXeEfgGcsp]")
#: The plugin's message sites: (file, call, index of the format argument, kind, prefix the call adds).
PLUGIN_SITES = [
    ("ephc_mujoco.c", "snprintf", 2, "MuJoCo model compile error (Python: ValueError)", ""),
    ("ephc_mujoco.c", "mju_error", 0, "MuJoCo model compile error (Python: ValueError)", ""),
    ("ephc_mujoco.c", "mju_warning", 0, "MuJoCo warning (mju_warning)", ""),
    ("model_file.c", "fail", 2, "MuJoCo model compile error: config model", "…: "),
    ("toml_reader.c", "fail", 1, "MuJoCo model compile error: config model", "…: line …: "),
]


def _c_format_message(argument, plugin_name):
    """The text of a C format argument (adjacent literals and PLUGIN_NAME) with each conversion as …."""
    pieces, position = [], 0
    argument = argument.replace("PLUGIN_NAME", f'"{plugin_name}"')
    for m in LITERAL_CPP.finditer(argument):
        if argument[position : m.start()].strip():
            return None  # a computed format (a variable), not a literal one
        text = m.group(1).encode().decode("unicode_escape")
        for k, part in enumerate(C_FORMAT.split(text.replace("%%", "\0"))):
            if k:
                pieces.append(None)
            pieces.append(part.replace("\0", "%"))
        position = m.end()
    if argument[position:].strip() or not pieces:
        return None
    return _join(pieces)


def plugin_errors():
    """The MuJoCo plugin's messages: compile errors (snprintf into its error buffer, mju_error), the
    runtime warnings (snprintf into a message for warn_once, mju_warning) and its readers' fail()."""
    plugin_name = re.search(r'#define PLUGIN_NAME "([^"]+)"', (PLUGIN_SOURCES / "ephc_mujoco.c").read_text()).group(1)
    rows = []
    for name, call, index, kind, prefix in PLUGIN_SITES:
        path = PLUGIN_SOURCES / name
        text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
        for m in re.finditer(rf"(?<![\w.]){call}\(", text):
            if re.search(r"(void|static)\s+$", text[max(0, m.start() - 20) : m.start()]):
                continue  # the definition
            parts = _top_level_split(_call_text(text, m.end() - 1))
            if len(parts) <= index:
                continue
            row_kind = kind
            if call == "snprintf":
                target = parts[0].strip()
                if target == "message":
                    row_kind = "MuJoCo warning (mju_warning, once per MjData)"
                elif target != "error":
                    continue  # a name or a key being formatted, not a message
            message = _c_format_message(parts[index], plugin_name)
            if message and message.strip("… ") and message != "…":
                rows.append(
                    dict(source=str(path.relative_to(ROOT)), kind=row_kind, parameter="", message=prefix + message)
                )
    return rows


def c_status_codes():
    header = (ROOT / "cpp" / "include" / "ephc" / "ephc.h").read_text()
    return [
        dict(code=int(m.group(2)), name=m.group(1), meaning=m.group(3).strip())
        for m in re.finditer(r"(EPHC_(?:OK|ERROR_\w+)) = (\d+),?\s*/\*\s*(.*?)\s*\*/", header)
    ]


def user_subroutine_codes():
    text = (ROOT / "python" / "ephc" / "export" / "templates" / "ephc_user_subroutine.c").read_text()
    return [
        dict(code=int(m.group(1)), name=m.group(2), meaning=m.group(3).strip())
        for m in re.finditer(r"^ \*\s+(\d+)\s+(EPHC_USER_E_\w+)\s+(.*)$", text, re.M)
    ]


def catalogue():
    """Distinct (kind, message) rows with their sources."""
    merged = {}
    for row in cpp_errors() + python_errors() + plugin_errors():
        key = (row["kind"], row["message"])
        merged.setdefault(key, dict(row, sources=set()))["sources"].add(row["source"])
    return sorted(merged.values(), key=lambda r: (r["sources"] != set(), sorted(r["sources"])[0], r["message"]))


#: Cause and fix by message pattern (first match wins); the message itself names the
#: parameter, the muscle index and the allowed range (docs/decisions.md#input-checks).
CAUSES = [
    # the ephc.muscles MuJoCo plugin (docs/mujoco.md, "Errors")
    (
        r"^ephc\.muscles.*(forces held|cannot write the plugin state)",
        "at run time the plugin met a step it cannot take (time moved back without the plugin state, a "
        "plugin state that is not this instance's, a rejected input); it warns once and holds the forces",
        "restore time with its plugin state (mj_setState with mjSTATE_PLUGIN, or mj_resetData); give valid inputs",
    ),
    (
        r"^ephc\.muscles.*(built for MuJoCo|plugin state values)",
        "the plugin library or the compiled model does not match what is loaded (another MuJoCo version, a "
        "model file changed after the model was compiled)",
        "let ephc.mujoco.plugin_library() rebuild the plugin; recompile the model",
    ),
    (
        r"^ephc\.muscles|^…: line …: ",
        "the MJCF's ephc.muscles instance, its config or its model file has the named problem",
        'fix the named actuator, config key or model-file field (docs/mujoco.md "Errors", docs/model_file.md)',
    ),
    # ephc.multibody stacked queries and the benchmark runner's scenarios suite
    (
        r"must have the same number of rows|\(n_samples",
        "stacked states (one row per sample) of the wrong shape, or with different row counts",
        "pass q and qdot (and tau) as (n_samples, n_dof) and t as a number or (n_samples,)",
    ),
    (
        r"ephc and MuJoCo end .* apart",
        "the two benchmarked runs integrate different motions (an end stop or contact engaged: MJCF cannot "
        "express them)",
        "benchmark a case that stays off end stops and contacts (smaller tensions, a shorter span)",
    ),
    # ephc.study (docs/study.md)
    (
        r"^scheduler … is unreachable|^scheduler … has no workers",
        "no Dask scheduler listens at the address, or none of its workers joined within the timeout",
        'start `dask scheduler` and `dask worker` processes (docs/study.md "On a laptop, on a cluster"), or '
        "leave --scheduler out for a LocalCluster",
    ),
    (
        r"^Dask workers … run ephc|^a Dask worker cannot run",
        "a Dask worker has another ephc version, cannot import the scenario or cannot read its data",
        "install the same ephc (with the extra study) on every worker; give data paths the workers can read",
    ),
    (
        r"another client .* is running this study",
        "a live `ephc study run` (or Study.run) holds the study",
        "wait for it or stop it; a client killed with SIGKILL is recognised as gone (on another host after 60 s)",
    ),
    (
        r"^storage … (holds|is|:)|^storage …: the",
        "the storage is not this study's record (another study's, not an Optuna journal, a folder, a bad URL)",
        "give another --storage (or --name), or the same definition as the stored study (ephc study show)",
    ),
    (
        r"^parameter … is unknown for scenario|^parameter …: … is refused|^--param |"
        r"is (reversed|empty) \(low|a log range needs low > 0",
        "a searched name the scenario does not have, or a range the scenario's options or model refuse",
        'use an options field or a model path listed in the message (docs/study.md "Parameters"), low < high',
    ),
    # ephc.validation.signals / ephc.validation.pulses / ephc.validation.scoring (docs/scoring.md)
    (
        r"data row|is not a number|lower > upper|not found in the header|the file is empty|"
        r"time must be strictly increasing, got|is not finite \(NaN or inf\)|expected shape \(n, |expected an \(n, ",
        "a bad signal or corridor file or array (missing column, non-number, NaN/inf, time not increasing, "
        "lower > upper)",
        "fix the named line (data row) and column; docs/scoring.md lists the accepted format",
    ),
    (
        r"ARCGen",
        "ARCGen's 1-SD ellipses do not join into one envelope at this resolution",
        "raise n_points or resolution (corridor_from_signals), or check that the curves overlap",
    ),
    (
        r"corridor covers time",
        "the corridor's time range is shorter than the signal's",
        "pass a corridor that covers the signal, or restrict the check with time_range",
    ),
    (
        r"is constant .* over the window|the signals do not overlap in time",
        "the ISO/TS 18571 rating needs two overlapping, non-constant signals",
        "rate over a window where both signals vary (t_range)",
    ),
    (
        r"not in the NBDL files' frame or units",
        "an NBDL record in another frame (e.g. the head relative to the sled) or unit (m/s^2, rad, m) than the "
        'files\' (docs/nbdl_frontal.md "Frames")',
        "convert it to the files' frame and units (head relative to T1 in mm, deg, g, rad/s^2) or read it with "
        "nbdl_subjects(..., check_frames=False)",
    ),
    (
        r"in the sled frame needs T1's displacement|frame 'sled' needs t1_x|are for frame 'sled'",
        "a comparison in the sled frame without T1's displacement records, or T1 records with the T1 frame",
        "give the run t1_disp (and t1_z) for the sled frame, or compare in the NBDL files' frame 'T1'",
    ),
    (
        r"^rate_nbdl, ",
        "one channel's rating failed; the rest of the message says why (e.g. a window outside the records)",
        "give a window inside the records (rate_nbdl t_range, ephc run nbdl-frontal --window)",
    ),
    (r"is not known: use", "an option name ephc does not know", "use one of the names the message lists"),
    (
        r"^state rejected: saved by|^state rejected: saved with",
        "the state comes from a controller built differently (n, delay_slots, mode, integrator or a parameter)",
        "load it into a controller built with exactly the same parameters and calcium_init",
    ),
    (
        r"^state rejected: layout version|byte order",
        "the state was written by another ephc layout version or on a machine of the other byte order",
        "load it with the ephc version (and machine type) that wrote it; states are not converted",
    ),
    (
        r"^state rejected: corrupt|not an ephc state|checksum",
        "the bytes are damaged, truncated or not a state at all",
        "use the bytes exactly as get_state / ephc_save_state returned them",
    ),
    (
        r"state buffer has|state needs|truncated",
        "the buffer is shorter than the state (or than ephc_state_size on save)",
        "pass the whole buffer; size it with state_size / ephc_state_size",
    ),
    (
        r"is out of range",
        "a value outside the allowed range (NaN and inf included)",
        "give a value in the range the message states (SI units)",
    ),
    (
        r"has size|expected .*n_muscles|shape|1-D|2-D|must hold the five",
        "an array of the wrong length or shape",
        "pass one value per muscle (n_muscles,) or a scalar; batches (n_steps, n_muscles)",
    ),
    (
        r"is unknown|must be '|not one of|unknown",
        "an option name ephc does not know",
        "use one of the names the message lists",
    ),
    (
        r"must be a|must hold|got ",
        "an object of the wrong type (a string, complex number, None, ...)",
        "pass the type the message names",
    ),
    (
        r"NULL|null",
        "a required pointer is NULL",
        "pass valid pointers (the handle from ephc_create, arrays of n values)",
    ),
]


def cause_and_fix(message):
    for pattern, cause, fix in CAUSES:
        if re.search(pattern, message):
            return cause, fix
    return "as the message states", "correct the named argument or call"


def _cell(text):
    return text.replace("|", "\\|").replace("\n", " ")


def generated_markdown():
    lines = [BEGIN, "", "### C ABI status codes (`ephc.h`)", "", "| code | name | meaning |", "|---|---|---|"]
    lines += [f"| {r['code']} | `{r['name']}` | {_cell(r['meaning'])} |" for r in c_status_codes()]
    lines += [
        "",
        "### Error codes of the exported user-subroutine file",
        "",
        "Returned by `ephc_user_init[_checked]` / `ephc_user_step` / the truss shim's `ierr`; "
        "`ephc_user_error_message(code)` gives the text.",
        "",
        "| code | name | meaning |",
        "|---|---|---|",
    ]
    lines += [f"| {r['code']} | `{r['name']}` | {_cell(r['meaning'])} |" for r in user_subroutine_codes()]
    lines += [
        "",
        "### Messages",
        "",
        "`…` stands for a computed part (a value, an index, a name). Python raises the C++ "
        "`InputError` as `ValueError`; the C ABI returns its status and `ephc_last_error()` "
        "gives the same text.",
        "",
        "| message | raised as | where | cause | fix |",
        "|---|---|---|---|---|",
    ]
    for row in catalogue():
        cause, fix = cause_and_fix(row["message"])
        where = ", ".join(sorted(s.replace("python/ephc/", "").replace("cpp/", "") for s in row["sources"]))
        lines.append(f"| `{_cell(row['message'])}` | {row['kind']} | {where} | {cause} | {fix} |")
    lines += ["", END]
    return "\n".join(lines)


def missing_from(markdown):
    """Messages (and codes) of the sources that docs/errors.md does not list."""
    missing = [r["message"] for r in catalogue() if f"`{_cell(r['message'])}`" not in markdown]
    missing += [r["name"] for r in c_status_codes() + user_subroutine_codes() if f"`{r['name']}`" not in markdown]
    return missing


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", help="regenerate the generated section of this markdown file")
    args = parser.parse_args(argv)
    if args.write:
        path = pathlib.Path(args.write)
        text = path.read_text() if path.exists() else f"# Errors\n\n{BEGIN}\n{END}\n"
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1]
        path.write_text(head + generated_markdown() + tail)
        print(f"{len(catalogue())} messages -> {path}")
    else:
        for row in catalogue():
            print(f"{row['kind'][:10]:10} {row['message']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
