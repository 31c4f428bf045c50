"""Processor-in-the-loop: the exported controller built for a Cortex-M and run under QEMU (issue 28, part 1).

``adaptcomp pil SCENARIO --law L --ts TS [--target m3|m4f] [--fixed FMT]`` exports the controller (double on the
M3, in software; ``--float`` with hard float on the M4F; fixed point on the M3 with ``--fixed``), writes a small
harness beside it (:func:`pil_files`), builds it with the GNU Arm toolchain and runs it on QEMU's MPS2 board of
that core with semihosting.  The harness reads the scenario's sampled-data run's measurements and reference in
blocks from the host, calls ``reset`` and ``step``, and writes back u and theta_hat with the SysTick count of each
step; the host compares them with the run (:func:`run_pil`).

Instructions are counted with QEMU's ``-icount shift=0`` (one instruction per nanosecond of virtual time): the
harness times each step with SysTick and calibrates SysTick against a loop of a known number of instructions.
The time per step at 168 MHz assumes one instruction per cycle (no flash wait states, no stalls): a lower bound.
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _validate as check
from ..errors import InputError, NotApplicable

__all__ = ["TARGETS", "Target", "pil_files", "run_pil", "PilResult", "tools_missing"]

PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"


@dataclass(frozen=True)
class Target:
    name: str
    core: str
    flags: tuple[str, ...]
    machine: str
    precision: str  # the export's precision: double (in software on the M3) or float (the M4F's FPU)


TARGETS = {
    "m3": Target("m3", "Cortex-M3", ("-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft"), "mps2-an385", "double"),
    "m4f": Target("m4f", "Cortex-M4F", ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"),
                  "mps2-an386", "float"),
}  # fmt: skip
CLOCK_HZ = 168e6
BLOCK = 64  # samples per semihosting read and write


def tools_missing() -> str | None:
    """Why PIL cannot run here (the tools that are missing, and the Debian packages), or None."""
    missing = [t for t in ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm") if shutil.which(t) is None]
    if missing:
        return (f"{', '.join(missing)} not found: processor-in-the-loop needs the GNU Arm toolchain and QEMU "
                f"(Debian: apt-get install {PACKAGES})")  # fmt: skip
    return None


_STARTUP = r"""/* pil_startup.c: the vector table, the reset handler and newlib's hooks, for a bare Cortex-M on QEMU */
#include <stdint.h>
extern int main(void);
extern void exit(int);
extern void initialise_monitor_handles(void);
extern uint32_t _estack, _sidata, _sdata, _edata, _sbss, _ebss;
void Reset_Handler(void);
static void Default_Handler(void) { for (;;) {} }
__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&_estack), Reset_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, 0, 0, 0, 0, Default_Handler, Default_Handler, 0, Default_Handler, Default_Handler};
void _init(void) {}
void _fini(void) {}
void Reset_Handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
#if defined(__ARM_FP)
    *(volatile uint32_t *)0xE000ED88 |= (0xFu << 20);  /* CPACR: CP10 and CP11, before the first float instruction */
    __asm volatile("dsb\n isb");
#endif
    initialise_monitor_handles();  /* rdimon: stdio over semihosting */
    exit(main());
}
"""

_LINKER = """/* pil.ld: QEMU's MPS2 (AN385, AN386): code in SSRAM1 at 0, data in SSRAM2/3 at 0x20000000 */
MEMORY { FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
         RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M }
_estack = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS {
  .text : { KEEP(*(.isr_vector)) *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; end = .; __end__ = .; } > RAM
}
"""


def pil_files(prefix: str, n: int, r: int, fixed: bool) -> dict[str, str]:
    """The harness beside an export: pil_main.c, pil_startup.c and pil.ld."""
    P, G = prefix, prefix.upper()
    if fixed:
        conv = "\n".join([*(f"            y[{i}] = {G}FIX(in[{i}], {G}FRAC_Y{i});" for i in range(n)),
                          *(f"            ref[{k}] = {G}FIX(in[{n + k}], {G}FRAC_REF{k});"
                            for k in range(n + 1))])  # fmt: skip
        decl = f"    int32_t y[{G}N], ref[{G}NREF], u = 0;"
        reset = f"{P}reset(&s, &p, y, ref)"
        step = f"{P}step(&s, &p, y, ref, &u)"
        back = "\n".join([f"            o[0] = {G}REAL(u, {G}FRAC_U);",
                          *(f"            o[{1 + j}] = {G}REAL(s.theta_hat[{j}], {G}FRAC_THETA{j});"
                            for j in range(r))])  # fmt: skip
    else:
        conv = "\n".join([*(f"            y[{i}] = ({P}real)in[{i}];" for i in range(n)),
                          *(f"            ref[{k}] = ({P}real)in[{n + k}];" for k in range(n + 1))])  # fmt: skip
        decl = f"    {P}real y[{G}N], ref[{G}NREF], u = 0;"
        reset = f"{P}reset(&s, &p, ({P}real)t, y, ref)"
        step = f"{P}step(&s, &p, ({P}real)t, y, ref, &u)"
        back = "\n".join(["            o[0] = (double)u;",
                          *(f"            o[{1 + j}] = (double)s.theta_hat[{j}];" for j in range(r))])  # fmt: skip
    width_in, width_out = 1 + 2 * n + 1, 1 + r + 1
    main = f"""/* pil_main.c: the processor-in-the-loop harness of {P}controller (written by adaptcomp export --pil).
 *
 * Reads pil_in.bin over semihosting: uint32 samples, then per sample double t, y[{n}], ref[{n + 1}]; calls
 * {P}reset at the first sample and {P}step at each, timed by SysTick; writes pil_out.bin: per sample double u,
 * theta_hat[{r}] and the step's SysTick count; then uint32 sizeof(state), sizeof(params), the calibration loop's
 * instructions and its SysTick count.
 */
#include <stdint.h>
#include <stdio.h>
#include "{P}controller.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018)
#define BLOCK {BLOCK}
#define IN {width_in}
#define OUT {width_out}

static double bin[BLOCK * IN], bout[BLOCK * OUT];

static uint32_t calibrate(uint32_t loops)
{{
    uint32_t t0, t1;
    t0 = SYST_CVR;
    __asm volatile("1: subs %0, %0, #1\\n bne 1b" : "+r"(loops) : : "cc");  /* 2 instructions a loop */
    t1 = SYST_CVR;
    return (t0 - t1) & 0xFFFFFFu;
}}

int main(void)
{{
    {P}params p;
    {P}state s;
{decl}
    uint32_t samples = 0, k = 0, head[4];
    FILE *fin = fopen("pil_in.bin", "rb"), *fout = fopen("pil_out.bin", "wb");
    if (!fin || !fout || fread(&samples, sizeof samples, 1, fin) != 1)
        return 2;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u;  /* on, the processor clock */
    {P}default_params(&p);
    while (k < samples) {{
        const uint32_t m = samples - k < BLOCK ? samples - k : BLOCK;
        uint32_t j;
        if (fread(bin, sizeof(double) * IN, m, fin) != m)
            return 3;
        for (j = 0; j < m; ++j, ++k) {{
            const double *in = bin + 1 + j * IN;
            double *o = bout + j * OUT;
            const double t = bin[j * IN];
            uint32_t t0, t1;
            (void)t;
{conv}
            if (k == 0 && {reset} != {G}OK)
                return 4;
            t0 = SYST_CVR;
            if ({step} != {G}OK)
                return 5;
            t1 = SYST_CVR;
{back}
            o[OUT - 1] = (double)((t0 - t1) & 0xFFFFFFu);
        }}
        if (fwrite(bout, sizeof(double) * OUT, m, fout) != m)
            return 6;
    }}
    head[0] = (uint32_t)sizeof s;
    head[1] = (uint32_t)sizeof p;
    head[2] = 2u * 100000u;
    head[3] = calibrate(100000u);
    fwrite(head, sizeof head, 1, fout);
    fclose(fout);
    fclose(fin);
    return 0;
}}
"""
    return {"pil_main.c": main, "pil_startup.c": _STARTUP, "pil.ld": _LINKER}


@dataclass
class PilResult:
    """What a PIL run measured, and its comparison with the run."""

    target: Target
    kind: str  # double, float or the fixed-point format
    u: np.ndarray
    theta_hat: np.ndarray
    run_u: np.ndarray
    run_theta_hat: np.ndarray
    flash: int  # the controller's text + data [bytes]
    ram: int  # its data + bss, and the caller's state and params structs [bytes]
    stack: int  # the deepest stack of step [bytes]
    instructions: float  # per step, the mean
    instructions_max: float
    files: dict[str, str] = field(default_factory=dict)
    host_u: np.ndarray | None = None  # the same C compiled for this machine (float, fixed point), on the same data
    host_theta_hat: np.ndarray | None = None

    @property
    def du_host(self) -> float | None:
        """max |u - u_host| / max |u_run|: the target against the same program built for the host."""
        if self.host_u is None:
            return None
        return float(np.abs(self.u - self.host_u).max() / max(1.0, float(np.abs(self.run_u).max())))

    @property
    def du(self) -> float:
        return float(np.abs(self.u - self.run_u).max() / max(1.0, float(np.abs(self.run_u).max())))

    @property
    def dtheta(self) -> float:
        return float(np.abs(self.theta_hat - self.run_theta_hat).max())

    @property
    def us_per_step(self) -> float:
        return self.instructions / CLOCK_HZ * 1e6

    def table(self) -> str:
        rows = [("target", f"{self.target.core} ({self.target.machine}), {self.kind}"),
                ("max |u - u_run| / max |u_run|", f"{self.du:.3g}"), ("max |theta_hat - run|", f"{self.dtheta:.3g}"),
                *([] if self.host_u is None else [("max |u - u_host| / max |u_run| (the same C on the host)",
                                                   f"{self.du_host:.3g}")]),
                ("flash (text + data of the controller)", f"{self.flash} B"),
                ("RAM (data + bss, state and params)", f"{self.ram} B"), ("stack of step", f"{self.stack} B"),
                ("instructions per step (mean / max)", f"{self.instructions:.0f} / {self.instructions_max:.0f}"),
                ("time per step at 168 MHz, 1 instruction a cycle", f"{self.us_per_step:.2f} us")]  # fmt: skip
        w = max(len(a) for a, _ in rows)
        return "\n".join(f"  {a:<{w}}  {b}" for a, b in rows)


def run_pil(scenario, law: str | None = None, *, ts: float | None = None, target: str = "m3",
            fixed: str | None = None, folder: str | Path | None = None,
            samples: int | None = None) -> PilResult:  # fmt: skip
    """Export, build for the target, run under QEMU on the scenario's sampled-data run, and compare."""
    from .controller import pick_law, scenario_settings
    from .export import export_scenario
    from .fixed import export_fixed, replay, sampled_run

    if target not in TARGETS:
        raise InputError(f"target must be one of {', '.join(TARGETS)}, got {check.show(target)}", field="target")
    tgt = TARGETS[target]
    if fixed is not None and target != "m3":
        raise InputError("--fixed runs on the Cortex-M3 (--target m3): the M4F's FPU runs --float", field="fixed")
    from ..parts.reference import Reference

    if not isinstance(scenario.reference, Reference):
        raise NotApplicable(f"{scenario.file}: the reference is a reference model; the harness feeds x1d and its "
                            "derivatives from the scenario's formula: give the scenario x1d = '...'",
                            field="reference")  # fmt: skip
    why = tools_missing()
    if why:
        raise NotApplicable(why, field="target")
    spec = pick_law(scenario, law)
    settings = scenario_settings(scenario, ts)
    ts = settings["ts"]

    if fixed is not None:
        ex = export_fixed(scenario, spec.label, ts=ts, fixed=fixed)
        Y, R, run_u, run_th = ex.run["y"], ex.run["ref"], ex.run["u"], ex.run["theta_hat"]
        T = ex.run["time"]
        kind = f"fixed {ex.fmt.text}"
    else:
        ex = export_scenario(scenario, spec.label, ts=ts, precision=tgt.precision, reference="input")
        res, Y, R = sampled_run(scenario, spec, settings, "there is no run to compare the target with")
        T, run_u, run_th = res.time, res.u, res.theta_hat
        kind = tgt.precision
    if samples is not None:
        T, Y, R, run_u, run_th = T[:samples], Y[:samples], R[:samples], run_u[:samples], run_th[:samples]
    n, r = Y.shape[1], run_th.shape[1]
    out = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="adaptcomp-pil-"))
    ex.write(out)
    files = pil_files(ex.prefix, n, r, fixed is not None)
    for name, text in files.items():
        (out / name).write_text(text)
    data = np.column_stack([T, Y, R]).astype("<f8")
    (out / "pil_in.bin").write_bytes(struct.pack("<I", len(T)) + data.tobytes())
    cc = ["arm-none-eabi-gcc", *tgt.flags, "-std=c99", "-O2"]
    ctrl = f"{ex.prefix}controller"
    _run([*cc, "-fstack-usage", "-fcallgraph-info=su", "-c", "-o", f"{ctrl}.o", f"{ctrl}.c"], out)
    _run([*cc, "-specs=rdimon.specs", "-nostartfiles", "-T", "pil.ld", "-o", "pil.elf", "pil_main.c", "pil_startup.c",
          f"{ctrl}.o", "-lm"], out)  # fmt: skip
    qemu = ["qemu-system-arm", "-M", tgt.machine, "-nographic", "-semihosting-config", "enable=on,target=native",
            "-icount", "shift=0", "-kernel", "pil.elf"]  # fmt: skip
    try:
        done = subprocess.run(qemu, cwd=out, capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"the PIL harness on QEMU {tgt.machine} did not finish in 600 s") from None
    if done.returncode != 0:
        raise RuntimeError(f"the PIL harness on QEMU {tgt.machine} exited with {done.returncode}: "
                           f"{(done.stderr or done.stdout)[-400:]}")  # fmt: skip
    raw = (out / "pil_out.bin").read_bytes()
    width = 1 + r + 1
    body = np.frombuffer(raw[: len(T) * width * 8], dtype="<f8").reshape(len(T), width)
    s_state, s_params, cal_instr, cal_ticks = struct.unpack("<4I", raw[len(T) * width * 8 :][:16])
    per_tick = cal_instr / max(cal_ticks, 1)
    ticks = body[:, -1]  # each sample's step alone (the reset is outside the timing)
    text, data_, bss = _size(out / f"{ctrl}.o")
    result = PilResult(target=tgt, kind=kind, u=body[:, 0], theta_hat=body[:, 1 : 1 + r], run_u=run_u,
                       run_theta_hat=run_th, flash=text + data_, ram=data_ + bss + s_state + s_params,
                       stack=_stack(out, ctrl), instructions=float(ticks.mean() * per_tick),
                       instructions_max=float(ticks.max() * per_tick), files=files)  # fmt: skip
    cc_host = shutil.which("cc")
    if cc_host and tgt.precision != "double" or (cc_host and fixed is not None):  # the same C on this machine
        import ctypes

        host = out / "host"
        host.mkdir(exist_ok=True)
        _run([cc_host, "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(host / "ctl.so"), str(out / f"{ctrl}.c"),
              "-lm"], out)  # fmt: skip
        lib = ctypes.CDLL(str(host / "ctl.so"))
        if fixed is not None:
            result.host_u, result.host_theta_hat, _ = replay(ex, lib, Y, R)
        else:
            result.host_u, result.host_theta_hat = _replay_real(ex, lib, T, Y, R)
    return result


def _replay_real(ex, lib, T, Y, R):
    """The compiled controller (float or double) over T, Y and the reference R: u and theta_hat."""
    import ctypes

    from .export import ctypes_structs

    Params, State = ctypes_structs(ex)
    real = ctypes.c_float if ex.precision == "float" else ctypes.c_double
    p, s = Params(), State()
    P = ex.prefix
    getattr(lib, f"{P}default_params")(ctypes.byref(p))
    reset, step = getattr(lib, f"{P}reset"), getattr(lib, f"{P}step")
    vp = ctypes.c_void_p
    reset.argtypes = [vp, vp, real, vp, vp]
    step.argtypes = [vp, vp, real, vp, vp, vp]
    y, ref, u = (real * Y.shape[1])(), (real * R.shape[1])(), real()
    U, TH = np.empty(len(T)), np.empty((len(T), ex.r))
    for k in range(len(T)):
        y[:], ref[:] = Y[k].tolist(), R[k].tolist()
        if k == 0 and reset(ctypes.byref(s), ctypes.byref(p), T[k], y, ref) != 0:
            raise RuntimeError("the host build's reset failed")
        if step(ctypes.byref(s), ctypes.byref(p), T[k], y, ref, ctypes.byref(u)) != 0:
            raise RuntimeError(f"the host build's step {k} failed")
        U[k], TH[k] = u.value, list(s.theta_hat)
    return U, TH


def _run(cmd, cwd) -> None:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd[:3]))} ... failed: {done.stderr[-600:]}")


def _size(obj: Path) -> tuple[int, int, int]:
    done = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"arm-none-eabi-size {obj.name} failed: {done.stderr[-300:]}")
    out = done.stdout
    text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
    return text, data, bss


def _stack(folder: Path, ctrl: str) -> int:
    """The deepest stack from <prefix>step, from -fcallgraph-info=su (each function's frame and its calls)."""
    ci = folder / f"{ctrl}.ci"
    frames, calls = {}, {}
    if ci.exists():
        text = ci.read_text()
        for m in re.finditer(r'node: \{ title: "([^"]+)" label: "([^"]*)"', text):
            size = re.search(r"(\d+) bytes", m.group(2))
            frames[m.group(1)] = int(size.group(1)) if size else 0
        for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
            calls.setdefault(m.group(1), []).append(m.group(2))
    step = next((t for t in frames if t.endswith("step")), None)
    if step is None:
        su = (folder / f"{ctrl}.su").read_text() if (folder / f"{ctrl}.su").exists() else ""
        m = re.search(r"step\s+(\d+)", su)
        return int(m.group(1)) if m else 0

    def deepest(fn, seen=()):
        if fn in seen:
            return 0
        return frames.get(fn, 0) + max((deepest(c, (*seen, fn)) for c in calls.get(fn, [])), default=0)

    return deepest(step)
