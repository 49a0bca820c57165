"""An FMU from a variable table and the package's C: the model description (FMI 2.0
co-simulation), the sources (a source FMU: every file a build needs, listed in the description's
``SourceFiles``), the binary for this platform compiled with the C compiler Python was built
with (the one ``pip install`` uses for the compiled twins), zipped atomically.

The layout follows the Modelica Association's Reference-FMUs: one glue (``glue.c``, the FMI 2
functions, ``glue3.c`` for FMI 3.0, ``common.c``), one folder a model (``plant/``,
``controller/``: its ``config.h`` and ``model.c``), the table written as ``vars.h`` /
``vars.c`` and the model's constant data (the bed, the observer) as ``data.c``.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .. import io
from .._version import __version__
from ..errors import ConfigurationError, CrusherError
from .variables import Table

EXT = Path(__file__).resolve().parent.parent / "_ext"
#: the package's C each FMU compiles (besides the generated vars.c and data.c)
#: one folder a model (``fmu/plant/``, ``fmu/controller/``: its config.h and model.c, as the
#: Reference-FMUs keep them) over the shared glue; then the package's C it calls
SOURCES = {
    "crusher_plant": ["fmu/glue.c", "fmu/common.c", "fmu/plant/model.c", "lagrange.c",
                      "bed.c"],
    "crusher_controller": ["fmu/glue.c", "fmu/common.c", "fmu/controller/model.c", "chain.c",
                           "lagrange.c", "laws.c", "stage.c", "closure.c", "bed.c", "css.c",
                           "supervise.c"],
}
MODEL_FOLDER = {"crusher_plant": "fmu/plant", "crusher_controller": "fmu/controller"}
#: whether the model's FMU states can be got, set and serialized (the plant's whole state is its
#: instance; the controller's compiled step keeps its memory outside it)
CAN_SAVE_STATE = {"crusher_plant": True, "crusher_controller": False}
HEADERS = ["fmu/model.h", "lagrange.h", "bed.h", "crusher_chain.h", "laws.h", "stage.h",
           "closure.h", "css.h", "supervise.h"]
#: each FMI version's glue (replacing fmu/glue.c) and headers
FMI = {2: ("fmu/glue.c", ["fmi2/fmi2Functions.h", "fmi2/fmi2FunctionTypes.h",
                          "fmi2/fmi2TypesPlatform.h"]),
       3: ("fmu/glue3.c", ["fmi3/fmi3Functions.h", "fmi3/fmi3FunctionTypes.h",
                           "fmi3/fmi3PlatformTypes.h"])}
#: the units the variables use, as SI base-unit exponents
UNITS = {"m": {"m": 1}, "rad": {"rad": 1}, "s": {"s": 1}, "N": {"kg": 1, "m": 1, "s": -2},
         "N.m": {"kg": 1, "m": 2, "s": -2}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
         "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
         "Hz": {"s": -1}, "1/s": {"s": -1}, "1/s2": {"s": -2}}
CAUSALITY = {"parameter": ("parameter", "fixed"), "input": ("input", "continuous"),
             "output": ("output", "continuous"), "calculated": ("local", "constant")}
C_KIND = {"parameter": 0, "input": 1, "output": 2, "calculated": 3}
COMPILER_MISSING = ("no C compiler: the FMU's binary is compiled on this machine with the "
                    "compiler Python was built with ({cc}); install it (Debian/Ubuntu: "
                    "apt-get install gcc; macOS: xcode-select --install)")


def platform_folder(version: int = 2) -> tuple[str, str]:
    """(the binaries/ folder of FMI ``version`` for this platform, the library's suffix)."""
    system, bits = platform.system(), 64 if platform.architecture()[0] == "64bit" else 32
    suffix = {"Linux": ".so", "Darwin": ".dylib", "Windows": ".dll"}.get(system)
    if suffix is None:
        raise ConfigurationError(f"FMU export: no FMI platform folder for {system}")
    if version == 3:  # FMI 3.0's platform tuples
        machine = platform.machine().lower()
        arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
        return f"{arch}-{system.lower()}", suffix
    folder = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}[system]
    return f"{folder}{bits}", suffix


def compiler() -> list[str]:
    """The C compiler command (the one Python was built with), or a :class:`CrusherError`
    saying what to install."""
    cc = shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")
    if not cc or shutil.which(cc[0]) is None:
        raise CrusherError(COMPILER_MISSING.format(cc=" ".join(cc) or "cc"))
    return cc


def _number(x: float) -> str:
    return repr(float(x)) if np.isfinite(x) else "0.0"


def _c_array(kind: str, name: str, values) -> str:
    values = list(values)
    if not values:
        values = ["0"]
    body = ",\n    ".join(", ".join(v for v in values[k:k + 4]) for k in range(0, len(values), 4))
    return f"const {kind} {name}[] = {{\n    {body}\n}};\n"


def vars_files(identifier: str, guid: str, table: Table, extra: dict,
               version: int = 2) -> tuple[str, str]:
    """(vars.h, vars.c) of ``table``: the counts, the blocks' value references, each
    variable's kind, name and start value; ``extra`` more macros (the law); FMI ``version``."""
    h = [f"/* Written by crusher-pin {__version__} (crusher_pin.fmu): the variables of "
         f"{identifier}.fmu, from the table its model description was written from. */",
         "#ifndef CRUSHER_FMU_VARS_H", "#define CRUSHER_FMU_VARS_H", "",
         *(["#define FMU_FMI3 1 /* FMI 3.0 (glue3.c) */"] if version == 3 else []),
         f'#define FMU_MODEL_IDENTIFIER "{identifier}"', f'#define FMU_GUID "{guid}"',
         f"#define FMU_NR {len(table.reals)}", f"#define FMU_NI {len(table.integers)}"]
    h += [f"#define {name} {vr}" for name, (_, vr) in sorted(table.blocks.items(),
                                                             key=lambda kv: kv[0])]
    h += [f"#define {k} {v}" for k, v in extra.items()]
    h += [f"#define FMU_CAN_SAVE_STATE {int(CAN_SAVE_STATE[identifier])}"]
    h += ["", '#include "config.h" /* the model\'s state (FMU_MODEL_STATE) */', "",
          "extern const double fmu_real_start[];", "extern const unsigned char fmu_real_kind[];",
          "extern const char *const fmu_real_name[];", "extern const int fmu_integer_start[];",
          "extern const unsigned char fmu_integer_kind[];", "", "#endif", ""]
    reals, ints = table.reals, table.integers
    c = [f"/* Written by crusher-pin {__version__}: the variables of {identifier}.fmu. */",
         '#include "vars.h"', "",
         _c_array("double", "fmu_real_start", [_number(v.start) for v in reals]),
         _c_array("unsigned char", "fmu_real_kind", [str(C_KIND[v.kind]) for v in reals]),
         "const char *const fmu_real_name[] = {\n    "
         + ",\n    ".join(f'"{v.name}"' for v in reals) + "\n};\n",
         _c_array("int", "fmu_integer_start", [str(int(v.start)) for v in ints]),
         _c_array("unsigned char", "fmu_integer_kind", [str(C_KIND[v.kind]) for v in ints])]
    return "\n".join(h), "\n".join(c)


def data_file(identifier: str, data: dict) -> str:
    """data.c: the model's constant arrays (None: an empty one, its length 0)."""
    out = [f"/* Written by crusher-pin {__version__}: the constant data of {identifier}.fmu. */",
           ""]
    for name, value in data.items():
        if isinstance(value, (int, np.integer)):
            out.append(f"const int {name} = {int(value)};\n")
            continue
        arr = np.zeros(0) if value is None else np.ravel(np.asarray(value, dtype=float))
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"FMU data {name}: not every value is finite")
        out.append(_c_array("double", name, [_number(v) for v in arr]))
        if name == "fmu_bed":
            out.append(f"const long fmu_bed_length = {arr.size};\n")
    return "\n".join(out)


def _units(table: Table, always=()) -> list[str]:
    """The UnitDefinitions rows of the units ``table`` uses (and ``always``)."""
    used = sorted({v.unit for v in table.reals + table.integers if v.unit} | set(always))
    return [f'    <Unit name="{u}"><BaseUnit '
            + " ".join(f'{k}="{e}"' for k, e in UNITS[u].items()) + "/></Unit>" for u in used]


def _stamp() -> str:
    """generationDateAndTime (SOURCE_DATE_EPOCH when set: reproducible FMUs)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(int(os.environ.get(
        "SOURCE_DATE_EPOCH", time.time()))))


def model_description(identifier: str, guid: str, table: Table, description: str,
                      sources: list[str], step: float, stop: float) -> str:
    """The FMI 2.0 co-simulation model description of ``table``."""
    units = _units(table)
    rows, outputs, initial = [], [], []
    index = 0
    for typ, variables in (("Real", table.reals), ("Integer", table.integers)):
        for vr, v in enumerate(variables):
            index += 1
            causality, variability = CAUSALITY[v.kind]
            if typ == "Integer" and variability == "continuous":
                variability = "discrete"
            attrs = f'name={quoteattr(v.name)} valueReference="{vr}" causality="{causality}" ' \
                    f'variability="{variability}"'
            if v.kind == "output":
                attrs += ' initial="calculated"'
                outputs.append(index)
                initial.append(index)
                start = ""
            else:
                start = f' start="{_number(v.start) if typ == "Real" else int(v.start)}"'
            unit = f' unit="{v.unit}"' if v.unit and typ == "Real" else ""
            rows.append(f'    <ScalarVariable {attrs}\n      description={quoteattr(v.description)}>\n'
                        f'      <{typ}{start}{unit}/>\n    </ScalarVariable>')
    files = "\n".join(f'      <File name="{Path(s).name}"/>' for s in sources)
    stamp = _stamp()
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="{identifier}"
  guid="{guid}"
  description={quoteattr(description)}
  author="crusher-pin developers"
  version="{__version__}"
  license="BSD-3-Clause (the FMI headers: BSD-2-Clause, the Modelica Association)"
  generationTool="crusher-pin {__version__}"
  generationDateAndTime="{stamp}"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="{identifier}"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="{str(CAN_SAVE_STATE[identifier]).lower()}"
    canSerializeFMUstate="{str(CAN_SAVE_STATE[identifier]).lower()}"
    providesDirectionalDerivative="false">
    <SourceFiles>
{files}
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{chr(10).join(units)}
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="why a call returned fmi2Error"/>
    <Category name="logAll" description="everything else"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="{_number(stop)}" stepSize="{_number(step)}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{chr(10).join(f'      <Unknown index="{k}"/>' for k in outputs)}
    </Outputs>
    <InitialUnknowns>
{chr(10).join(f'      <Unknown index="{k}"/>' for k in initial)}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def model_description3(identifier: str, guid: str, table: Table, description: str,
                       step: float, stop: float) -> str:
    """The FMI 3.0 co-simulation model description of ``table``: one namespace of value
    references (Float64 from 0, Int32 after them, then the independent ``time``)."""
    units = _units(table, always=("s",))  # time's
    rows, outputs = [], []
    nr = len(table.reals)
    for typ, offset, variables in (("Float64", 0, table.reals), ("Int32", nr, table.integers)):
        for k, v in enumerate(variables):
            vr = offset + k
            causality, variability = CAUSALITY[v.kind]
            if typ == "Int32" and variability == "continuous":
                variability = "discrete"
            attrs = f'name={quoteattr(v.name)} valueReference="{vr}" causality="{causality}" ' \
                    f'variability="{variability}"'
            if v.kind == "output":
                attrs += ' initial="calculated"'
                outputs.append(vr)
            else:
                attrs += f' start="{_number(v.start) if typ == "Float64" else int(v.start)}"'
            if v.unit and typ == "Float64":
                attrs += f' unit="{v.unit}"'
            rows.append(f'    <{typ} {attrs}\n      description={quoteattr(v.description)}/>')
    time_vr = nr + len(table.integers)
    rows.insert(0, f'    <Float64 name="time" valueReference="{time_vr}" causality="independent" '
                   f'variability="continuous" description="the simulation time" unit="s"/>')
    stamp = _stamp()
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="{identifier}"
  instantiationToken="{guid}"
  description={quoteattr(description)}
  author="crusher-pin developers"
  version="{__version__}"
  license="BSD-3-Clause (the FMI headers: BSD-2-Clause, the Modelica Association)"
  generationTool="crusher-pin {__version__}"
  generationDateAndTime="{stamp}"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="{identifier}"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="{str(CAN_SAVE_STATE[identifier]).lower()}"
    canSerializeFMUState="{str(CAN_SAVE_STATE[identifier]).lower()}"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    hasEventMode="false"
    maxOutputDerivativeOrder="0"
    canReturnEarlyAfterIntermediateUpdate="false"
    providesIntermediateUpdate="false"/>
  <UnitDefinitions>
{chr(10).join(units)}
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="why a call returned fmi3Error"/>
    <Category name="logAll" description="everything else"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="{_number(stop)}" stepSize="{_number(step)}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
{chr(10).join(f'    <Output valueReference="{k}"/>' for k in outputs)}
{chr(10).join(f'    <InitialUnknown valueReference="{k}"/>' for k in outputs)}
  </ModelStructure>
</fmiModelDescription>
"""


def build_description(identifier: str, files: list[str]) -> str:
    """FMI 3.0's sources/buildDescription.xml: what a source build compiles."""
    rows = "\n".join(f'      <SourceFile name="{f}"/>' for f in files)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{identifier}">
    <SourceFileSet language="C99">
{rows}
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def guid_of(identifier: str, table: Table, data: dict, extra: dict, version: int = 2) -> str:
    """A GUID that changes with anything the binary depends on: the table, the data, the C."""
    h = hashlib.sha256(identifier.encode())
    for v in table.reals + table.integers:
        h.update(f"{v.name}|{v.type}|{v.kind}|{v.start!r}|{v.unit}".encode())
    for k, v in sorted(data.items()):
        h.update(k.encode())
        h.update(np.ascontiguousarray(np.zeros(0) if v is None else v, dtype=float).tobytes())
    h.update(repr(sorted(extra.items())).encode())
    h.update(f"FMI {version}, states {CAN_SAVE_STATE[identifier]}".encode())
    for rel in sources_of(identifier, version) + headers_of(identifier, version):
        h.update((EXT / rel).read_bytes())
    d = h.hexdigest()
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


def sources_of(identifier: str, version: int) -> list[str]:
    """The package's C files of FMU ``identifier`` in FMI ``version`` (its glue first)."""
    return [FMI[version][0] if rel == "fmu/glue.c" else rel for rel in SOURCES[identifier]]


def headers_of(identifier: str, version: int) -> list[str]:
    """The headers FMU ``identifier`` of FMI ``version`` compiles with (its model's config.h)."""
    return HEADERS + [f"{MODEL_FOLDER[identifier]}/config.h"] + FMI[version][1]


def write_sources(folder: Path, identifier: str, table: Table, data: dict, extra: dict,
                  guid: str, version: int = 2) -> list[str]:
    """The FMU's sources/ in ``folder``: the package's C flattened, vars.h, vars.c, data.c;
    returns the files to compile."""
    folder.mkdir(parents=True, exist_ok=True)
    for rel in sources_of(identifier, version) + headers_of(identifier, version):
        src = EXT / rel
        if not src.is_file():
            raise CrusherError(f"FMU export: {src} is missing from the package (reinstall "
                               f"crusher-pin)")
        shutil.copyfile(src, folder / Path(rel).name)
    vh, vc = vars_files(identifier, guid, table, extra, version)
    (folder / "vars.h").write_text(vh)
    (folder / "vars.c").write_text(vc)
    (folder / "data.c").write_text(data_file(identifier, data))
    files = [Path(rel).name for rel in sources_of(identifier, version)] + ["vars.c", "data.c"]
    if version == 3:
        (folder / "buildDescription.xml").write_text(build_description(identifier, files))
    return files


def compile_binary(sources: Path, files: list[str], out: Path) -> None:
    """The shared library ``out`` from ``files`` in ``sources`` (the FMI functions exported,
    everything else hidden), or a :class:`CrusherError` with the compiler's first error."""
    cc = compiler()
    cmd = cc + ["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-I", str(sources),
                *[str(sources / f) for f in files], "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        first = next((ln for ln in proc.stderr.splitlines() if "error" in ln),
                     proc.stderr.strip().splitlines()[0] if proc.stderr.strip() else "")
        raise CrusherError(f"FMU export: the C compiler failed ({' '.join(cc)}): {first}")


def write_fmu(path: Path, identifier: str, table: Table, data: dict, description: str,
              step: float, stop: float, extra: dict | None = None, version: int = 2) -> Path:
    """``path`` (a .fmu of FMI ``version``, 2 or 3): the model description, sources/, the
    binary for this platform and documentation/, written atomically (nothing half-written is
    left on a failure)."""
    extra = {} if extra is None else extra
    if version not in FMI:
        raise ConfigurationError(f"FMI version {version!r}: 2 or 3")
    compiler()  # before any work: say what to install
    guid = guid_of(identifier, table, data, extra, version)
    folder, suffix = platform_folder(version)
    with tempfile.TemporaryDirectory(prefix="crusher-fmu-") as tmp:
        root = Path(tmp)
        files = write_sources(root / "sources", identifier, table, data, extra, guid, version)
        (root / "binaries" / folder).mkdir(parents=True)
        compile_binary(root / "sources", files, root / "binaries" / folder /
                       f"{identifier}{suffix}")
        (root / "modelDescription.xml").write_text(
            model_description(identifier, guid, table, description, files, step, stop)
            if version == 2 else
            model_description3(identifier, guid, table, description, step, stop))
        (root / "documentation").mkdir()
        (root / "documentation" / "index.html").write_text(
            f"<html><body><h1>{identifier}</h1><p>{description}</p><p>Written by crusher-pin "
            f"{__version__}: see its README, \"Use it in Simulink / OpenModelica\".</p>"
            f"</body></html>\n")
        with io.atomic_path(path) as tmp_path, zipfile.ZipFile(tmp_path, "w",
                                                               zipfile.ZIP_DEFLATED) as z:
            for p in sorted(root.rglob("*")):
                if p.is_file():
                    z.write(p, p.relative_to(root).as_posix())
    return path
