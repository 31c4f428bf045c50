"""The controller and the plant as FMI 2.0 co-simulation FMUs (issue 28, part 2).

``adaptcomp export SCENARIO --law L --ts TS --fmu OUT.fmu [--plant-fmu PLANT.fmu]``.

* The controller FMU is the exported C (:func:`adaptcomp.deploy.export.export_scenario`, double) with the FMI glue
  around it: a fixed step Ts, inputs y (and x^d, x1d^(n) when the reference is an input), outputs u and theta_hat,
  and every field of the parameter struct but Ts as a tunable parameter (the gains, P, Gamma, theta_hat0, adapt,
  the limits; new gains k solve P again, as ``fc_set_gains`` does, and gains that do not make A Hurwitz are an
  error).  Its outputs at a communication point are those of the sample at that point's inputs (u is held over
  the next step): a master sets y, reads u, then steps.
* The plant FMU is the scenario's truth (its friction states, b, d(t)), integrated by its RK4 substeps with u
  held over each step, and its sensors (the quantizer and the seeded noise); its outputs are the measured y and
  the true state.

FMI 2.0 and not 3.0: it is the version that Simulink (FMU Import), OpenModelica, Dymola and FMPy all import today;
FMI 3.0 import is recent or partial in the first two.  Each FMU carries its sources and a binary for this platform
(``binaries/linux64`` here), built with the system's C compiler.  The FMI headers are the standard's (2-clause
BSD), in ``adaptcomp/templates/fmi2``.
"""

from __future__ import annotations

import hashlib
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape

from .._version import __version__
from ..errors import InputError, NotApplicable

__all__ = ["export_fmu", "export_plant_fmu", "FMI_VERSION"]

FMI_VERSION = "2.0"


def _platform() -> tuple[str, str]:
    """FMI 2.0's name of this platform's binaries folder and its shared library's suffix; FMI 2.0 names x86 only."""
    system = {"Linux": ("linux", ".so"), "Darwin": ("darwin", ".dylib"), "Windows": ("win", ".dll")}.get(
        platform.system()
    )
    if system is None or platform.machine().lower() not in ("x86_64", "amd64", "i386", "i686", "x86"):
        here = f"{platform.system()} on {platform.machine()}"
        raise NotApplicable(f"FMI 2.0 names binaries for x86 Linux, macOS and Windows only; this is {here}: take "
                            "the FMU's sources to your tool's build", field="fmu")  # fmt: skip
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    return system[0] + bits, system[1]


def _headers() -> dict[str, str]:
    from importlib import resources

    base = resources.files("adaptcomp").joinpath("templates", "fmi2")
    return {name: base.joinpath(name).read_text() for name in ("fmi2Functions.h", "fmi2FunctionTypes.h",
                                                             "fmi2TypesPlatform.h")}  # fmt: skip


def _compiler() -> str:
    cc = shutil.which("cc")
    if cc is None:
        raise NotApplicable("an FMU carries a binary for this platform, built with its C compiler: no cc was found",
                            field="fmu")  # fmt: skip
    return cc


def _guid(text: str) -> str:
    h = hashlib.md5(text.encode()).hexdigest()
    return "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"


def _var(name, vr, causality, variability, start=None, description="", initial=None) -> str:
    attrs = f'name="{escape(name)}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
    if initial:
        attrs += f' initial="{initial}"'
    if description:
        attrs += f' description="{escape(description, {chr(34): "&quot;"})}"'
    real = f'<Real start="{start!r}"/>' if start is not None else "<Real/>"
    return f"    <ScalarVariable {attrs}>{real}</ScalarVariable>"


def _model_description(name, identifier, description, variables, outputs, inputs, sources, ts, stop,
                       start: float = 0.0) -> str:  # fmt: skip
    deps = " ".join(str(i) for i in inputs)
    unknowns = "\n".join(f'      <Unknown index="{i}"' + (f' dependencies="{deps}"' if deps else ' dependencies=""')
                         + "/>" for i in outputs)  # fmt: skip
    body = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{FMI_VERSION}" modelName="{escape(name, {chr(34): "&quot;"})}" guid="@GUID@"
  description="{escape(description, {chr(34): "&quot;"})}" generationTool="adaptcomp {__version__}"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="false"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false">
    <SourceFiles>
{chr(10).join(f'      <File name="{s}"/>' for s in sources)}
    </SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="{start!r}" stopTime="{stop!r}" stepSize="{ts!r}"/>
  <ModelVariables>
{chr(10).join(variables)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""
    return body.replace("@GUID@", _guid(body))


_COMMON = r"""
/* the FMI 2.0 functions an FMU for co-simulation has and this one does not use */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{ (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real stop)
{ Inst *m = (Inst *)c; (void)tolDef; (void)tol; (void)stopDef; (void)stop; m->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{ (void)c; (void)s; (void)n; return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{ (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{ (void)c; (void)vr; (void)n; (void)order; (void)v; return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{ (void)c; (void)vr; (void)n; (void)order; (void)v; return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }

static void say(Inst *m, fmi2Status status, const char *what)
{
    if (m->cb.logger)
        m->cb.logger(m->cb.componentEnvironment, m->name, status, "error", "%s", what);
}

static int fixed_step(Inst *m, fmi2Real h)
{
    const double ts = TS;
    if (h < ts * (1.0 - 1e-9) || h > ts * (1.0 + 1e-9)) {
        say(m, fmi2Error, "this FMU runs at its fixed step Ts only (its DefaultExperiment stepSize)");
        return 0;
    }
    return 1;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    Inst *m;
    (void)location; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, GUID) != 0)
        return NULL;
    m = (Inst *)calloc(1, sizeof(Inst));
    if (!m)
        return NULL;
    if (cb)
        m->cb = *cb;
    strncpy(m->name, name ? name : "", sizeof m->name - 1);
    start(m);
    return m;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Inst *m = (Inst *)c;
    start(m);
    return fmi2OK;
}
"""


def _controller_glue(ex, n_in: int, params: list[tuple[str, int, int]], vr_u: int, vr_th: int, guid: str,
                     given_ref: bool, starts: list[float]) -> str:  # fmt: skip
    P, G = ex.prefix, ex.prefix.upper()
    start_in = "".join(f"    m->in[{i}] = ({P}real){v!r};\n" for i, v in enumerate(starts))
    get_params = "\n".join(f"        if (vr[i] >= {vr} && vr[i] < {vr + size}) {{ v[i] = (fmi2Real)m->p.{f}"
                           + ("" if f == "ts" and size == 1 else f"[vr[i] - {vr}]") + "; continue; }"
                           for f, size, vr in params)  # fmt: skip
    set_params = []
    for f, size, vr in params:
        if f == "k":
            set_params.append(f"        if (vr[i] >= {vr} && vr[i] < {vr + size}) {{ k[vr[i] - {vr}] = ({P}real)v[i]; "
                              "gains = 1; continue; }")  # fmt: skip
        else:
            set_params.append(f"        if (vr[i] >= {vr} && vr[i] < {vr + size}) {{ "
                              f"q.{f}[vr[i] - {vr}] = ({P}real)v[i]; changed = 1; continue; }}")  # fmt: skip
    ref_arg = "m->ref" if given_ref else "NULL"
    return f"""/* fmu_controller.c: the FMI 2.0 co-simulation glue around {P}controller (adaptcomp export --fmu). */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "{P}controller.h"

#define GUID "{guid}"
#define TS {G}TS
#define NIN {n_in}
#define VR_U {vr_u}
#define VR_TH {vr_th}

typedef struct {{
    {P}params p;
    {P}state s0, s1;        /* the state at this communication point, and after its sample */
    {P}real in[NIN], ref[{G}NREF];
    double u, th[{G}R];
    int started, computed;
    double t;
    fmi2CallbackFunctions cb;
    char name[64];
}} Inst;

static void start(Inst *m)
{{
    memset(&m->s0, 0, sizeof m->s0);
    {P}default_params(&m->p);
    m->started = m->computed = 0;
    m->u = 0.0;
    memset(m->th, 0, sizeof m->th);
{start_in}}}
{_COMMON}
/* the sample at this communication point's inputs: from s0 (reset at the first), into s1 */
static fmi2Status compute(Inst *m)
{{
    {P}real u = 0;
    int i, err = 0;
    const {P}real *y = m->in;
{"    for (i = 0; i < " + G + "NREF; ++i) m->ref[i] = m->in[" + G + "N + i];" if given_ref else ""}
    m->s1 = m->s0;
    if (!m->started)
        err = {P}reset(&m->s1, &m->p, ({P}real)m->t, y, {ref_arg});
    if (!err)
        err = {P}step(&m->s1, &m->p, ({P}real)m->t, y, {ref_arg}, &u);
    if (err) {{
        say(m, fmi2Error, "the controller refused the sample (a measurement or a signal not finite)");
        return fmi2Error;
    }}
    m->u = (double)u;
    for (i = 0; i < {G}R; ++i)
        m->th[i] = (double)m->s1.theta_hat[i];
    m->computed = 1;
    return fmi2OK;
}}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{{
    Inst *m = (Inst *)c;
    size_t i;
    for (i = 0; i < n; ++i) {{
        if (vr[i] < NIN) {{ v[i] = (fmi2Real)m->in[vr[i]]; continue; }}
        if (vr[i] == VR_U || (vr[i] >= VR_TH && vr[i] < VR_TH + {G}R)) {{
            if (!m->computed && compute(m) != fmi2OK)
                return fmi2Error;
            v[i] = vr[i] == VR_U ? m->u : m->th[vr[i] - VR_TH];
            continue;
        }}
{get_params}
        return fmi2Error;
    }}
    return fmi2OK;
}}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{{
    Inst *m = (Inst *)c;
    {P}params q = m->p;  /* the call's parameters, on a copy: a refused call leaves them as they were */
    {P}real k[{G}N], in[NIN];
    int gains = 0, changed = 0;
    size_t i;
    for (i = 0; i < {G}N; ++i)
        k[i] = q.k[i];
    for (i = 0; i < NIN; ++i)
        in[i] = m->in[i];
    for (i = 0; i < n; ++i) {{
        if (vr[i] < NIN) {{ in[vr[i]] = ({P}real)v[i]; changed = 1; continue; }}
{chr(10).join(set_params)}
        say(m, fmi2Error, "fmi2SetReal: a value reference that is not an input or a parameter of this FMU");
        return fmi2Error;
    }}
    if (gains && {P}set_gains(&q, k) != {G}OK) {{  /* P solved for the new gains, or the gains refused */
        say(m, fmi2Error, "gains k that do not make A Hurwitz: the parameters are unchanged");
        return fmi2Error;
    }}
    m->p = q;
    for (i = 0; i < NIN; ++i)
        m->in[i] = in[i];
    if (gains || changed)
        m->computed = 0;
    return fmi2OK;
}}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{{
    Inst *m = (Inst *)c;
    (void)noSetPrior;
    if (!fixed_step(m, h))
        return fmi2Error;
    m->t = t;
    if (!m->computed && compute(m) != fmi2OK)
        return fmi2Error;
    m->s0 = m->s1;  /* the sample is done: u is held over [t, t + h) */
    m->started = 1;
    m->computed = 0;
    m->t = t + h;
    return fmi2OK;
}}
"""


def _zip(out: Path, files: dict[str, str | bytes]) -> Path:
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError(f"an FMU's file name ends in .fmu, got {str(out)!r}", field="fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
    tmp.replace(out)  # all or nothing
    return out


def _build(sources: dict[str, str], identifier: str) -> bytes:
    cc = _compiler()
    with tempfile.TemporaryDirectory() as d:
        for name, text in sources.items():
            Path(d, name).write_text(text)
        so = Path(d, identifier + ".so")
        done = subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-I", d, "-o", str(so),
                               *[str(Path(d, s)) for s in sources if s.endswith(".c")], "-lm"],
                              capture_output=True, text=True)  # fmt: skip
        if done.returncode != 0:
            raise RuntimeError(f"the FMU's binary did not build: {done.stderr[-600:]}")
        return so.read_bytes()


def export_fmu(scenario, law: str | None = None, *, ts: float | None = None, out, reference: str = "generated",
               prefix: str = "fc_") -> Path:  # fmt: skip
    """The controller of one law of a scenario as an FMI 2.0 co-simulation FMU at ``out`` (a .fmu file)."""
    from .export import export_scenario

    _platform()  # refused before any work where FMI 2.0 has no name for this platform's binaries
    ex = export_scenario(scenario, law, ts=ts, prefix=prefix, reference=reference)
    n, r = ex.n, ex.r
    given = not ex.generated_reference
    names = [f"y[{i + 1}]" for i in range(n)] + ([f"ref[{k + 1}]" for k in range(n + 1)] if given else [])
    n_in = len(names)
    x0 = list(scenario.x0)
    variables, vr = [], 0
    for i in range(n):
        variables.append(_var(f"y[{i + 1}]", vr, "input", "discrete", float(x0[i]), f"the measured x{i + 1}"))
        vr += 1
    if given:
        for k in range(n + 1):
            variables.append(_var(f"ref[{k + 1}]", vr, "input", "discrete", 0.0, f"x1d^({k})"))
            vr += 1
    vr_u = vr
    variables.append(_var("u", vr, "output", "discrete", None, "the applied control of the sample", "calculated"))
    vr += 1
    vr_th = vr
    for j in range(r):
        variables.append(_var(f"theta_hat[{j + 1}]", vr, "output", "discrete", None,
                              "the estimate that produced u", "calculated"))  # fmt: skip
        vr += 1
    params = []
    for f, size, vals, doc in ex.params:
        if f == "ts":
            continue
        params.append((f, size, vr))
        for i in range(size):
            nm = f if size == 1 else f"{f}[{i + 1}]"
            variables.append(_var(nm, vr, "parameter", "tunable", float(vals[i]), doc))
            vr += 1
    outputs = list(range(n_in + 1, n_in + 2 + r))  # 1-based: u and theta_hat follow the inputs
    identifier = f"{prefix}controller_fmu"
    sources = {"fmu_controller.c": "", f"{prefix}controller.c": ex.files[f"{prefix}controller.c"],
               f"{prefix}controller.h": ex.files[f"{prefix}controller.h"], **_headers()}  # fmt: skip
    md = _model_description(f"{scenario.name}-{law or scenario.laws[0].label}-controller", identifier,
                            f"adaptcomp: the {law or scenario.laws[0].label} controller of {scenario.name}, Ts = "
                            f"{ex.ts!r} s", variables, outputs, list(range(1, n_in + 1)),
                            ["fmu_controller.c", f"{prefix}controller.c"], ex.ts,
                            float(scenario.simulation.t_end), float(scenario.simulation.t0))  # fmt: skip
    guid = md.split('guid="', 1)[1].split('"', 1)[0]
    starts = [float(x0[i]) for i in range(n)] + ([0.0] * (n + 1) if given else [])  # as the XML's start values
    sources["fmu_controller.c"] = _controller_glue(ex, n_in, params, vr_u, vr_th, guid, given, starts)
    binary = _build(sources, identifier)
    folder, suffix = _platform()
    files = {"modelDescription.xml": md, f"binaries/{folder}/{identifier}{suffix}": binary}
    files.update({f"sources/{name}": text for name, text in sources.items()})
    return _zip(out, files)


def export_plant_fmu(scenario, law: str | None = None, *, ts: float | None = None, out,
                     prefix: str = "fc_") -> Path:  # fmt: skip
    """The scenario's truth and its sensors as an FMI 2.0 co-simulation FMU at ``out``: input u, outputs the
    measured y and the true state, one step of Ts in its RK4 substeps with u held."""
    import dataclasses

    import numpy as np

    from ..kernel.loop import assemble_with_values
    from ..parts.sampled import Sampled
    from .cfiles import plant_c
    from .controller import pick_law, scenario_settings
    from .export import _sensed, check_prefix

    check_prefix(prefix)
    _platform()
    spec = pick_law(scenario, law)
    settings = scenario_settings(scenario, ts)
    ts = settings["ts"]
    rz = scenario.realism
    substeps = rz.controller.substeps if rz.controller is not None and rz.controller.substeps else None
    if substeps is None:
        from ..simulate import resolve_substeps

        probe = dataclasses.replace(rz, controller=Sampled(ts=ts), chosen=None)
        sim = scenario.simulation
        substeps = resolve_substeps(probe, scenario.plant, scenario.reference, dt=min(sim.dt, ts), t0=sim.t0,
                                    t_end=sim.t_end, x0=np.asarray(scenario.x0, float)).controller.substeps  # fmt: skip
    truth = dataclasses.replace(rz, controller=Sampled(ts=ts, substeps=substeps, delay=settings["delay"]),
                                sensors=_sensed(rz.sensors), chosen=None)  # fmt: skip
    loop, values = assemble_with_values(scenario.plant, scenario.control, spec.law, scenario.reference, truth)
    p = loop.pack(values)
    P, G = prefix, prefix.upper()
    lines, sense_fn, _, _, nx, z0 = plant_c(loop, p, scenario.x0, P, G)
    n = loop.n
    variables = [_var("u", 0, "input", "discrete", 0.0, "the applied control, held over the step")]
    for i in range(n):
        variables.append(_var(f"y[{i + 1}]", 1 + i, "output", "discrete", None, f"the measured x{i + 1}",
                              "calculated"))  # fmt: skip
    names = loop.names_of("plant", "friction")
    for j in range(nx):
        variables.append(_var(f"x[{j + 1}]", 1 + n + j, "output", "continuous", None, f"the truth's {names[j]}",
                              "calculated"))  # fmt: skip
    outputs = list(range(2, 2 + n + nx))
    identifier = f"{prefix}plant_fmu"
    md = _model_description(f"{scenario.name}-plant", identifier, f"adaptcomp: the truth of {scenario.name} and its "
                            f"sensors, Ts = {ts!r} s in {substeps} RK4 substeps", variables, outputs, [],
                            ["fmu_plant.c"], ts, float(scenario.simulation.t_end),
                            float(scenario.simulation.t0))  # fmt: skip
    guid = md.split('guid="', 1)[1].split('"', 1)[0]
    lit = ", ".join(repr(float(v)) for v in z0)
    measure = ("    sense(m->k, m->x, m->y);" if sense_fn else
               f"    {{ int i; for (i = 0; i < {n}; ++i) m->y[i] = m->x[i]; }}")  # fmt: skip
    glue = f"""/* fmu_plant.c: the scenario's truth and its sensors as an FMI 2.0 co-simulation FMU (adaptcomp export
   --plant-fmu): {substeps} classical RK4 substeps of Ts with u held, as adaptcomp's sampled-data runs do. */
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include "fmi2Functions.h"

#define GUID "{guid}"
#define TS {ts!r}
#define NX {nx}
#define N {n}
#define G_N {n}

typedef struct {{
    double x[NX], y[N], u, t;
    long k;
    fmi2CallbackFunctions cb;
    char name[64];
}} Inst;

static const double X0[NX] = {{{lit}}};

static void plant_rhs(double t, const double *x, double u, double *dx)
{{
    (void)t; (void)u;
{chr(10).join(lines)}
}}
{sense_fn.replace(G + "N", "G_N")}
static void measure_now(Inst *m)
{{
{measure}
}}

static void start(Inst *m)
{{
    memcpy(m->x, X0, sizeof m->x);
    m->u = 0.0;
    m->k = 0;
    measure_now(m);
}}
{_COMMON}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{{
    Inst *m = (Inst *)c;
    size_t i;
    for (i = 0; i < n; ++i) {{
        if (vr[i] == 0) v[i] = m->u;
        else if (vr[i] <= N) v[i] = m->y[vr[i] - 1];
        else if (vr[i] <= N + NX) v[i] = m->x[vr[i] - 1 - N];
        else return fmi2Error;
    }}
    return fmi2OK;
}}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{{
    Inst *m = (Inst *)c;
    size_t i;
    for (i = 0; i < n; ++i) {{
        if (vr[i] != 0)
            return fmi2Error;
        m->u = v[i];
    }}
    return fmi2OK;
}}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{{
    Inst *m = (Inst *)c;
    double xt[NX], k1[NX], k2[NX], k3[NX], k4[NX];
    const double hs = TS / {substeps}.0;
    int i, j;
    (void)noSetPrior;
    if (!fixed_step(m, h))
        return fmi2Error;
    m->t = t;
    for (j = 0; j < {substeps}; ++j) {{
        const double tc = t + j * hs;
        plant_rhs(tc, m->x, m->u, k1);
        for (i = 0; i < NX; ++i) xt[i] = m->x[i] + 0.5 * hs * k1[i];
        plant_rhs(tc + 0.5 * hs, xt, m->u, k2);
        for (i = 0; i < NX; ++i) xt[i] = m->x[i] + 0.5 * hs * k2[i];
        plant_rhs(tc + 0.5 * hs, xt, m->u, k3);
        for (i = 0; i < NX; ++i) xt[i] = m->x[i] + hs * k3[i];
        plant_rhs(tc + hs, xt, m->u, k4);
        for (i = 0; i < NX; ++i) m->x[i] = m->x[i] + hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }}
    m->k += 1;
    m->t = t + h;
    measure_now(m);
    return fmi2OK;
}}
"""
    sources = {"fmu_plant.c": glue, **_headers()}
    binary = _build(sources, identifier)
    folder, suffix = _platform()
    files = {"modelDescription.xml": md, f"binaries/{folder}/{identifier}{suffix}": binary}
    files.update({f"sources/{name}": text for name, text in sources.items()})
    return _zip(out, files)
