"""Instructions per controller step and per detected frame on aarch64 and x86-64, counted
under qemu-user, and the vector arithmetic of the compiled hot loops: writes
bench/results/arm64.md.

Timings under an emulator mean nothing; instruction counts do. qemu runs the workloads of
bench/ (controller_steps: the default controller, refined, 21 x 21, m = 10; detector_frames:
the mark detector over apps/config/sample_frames) with tools/arm64_insn_plugin.c, a TCG
plugin that counts each translated block's executions inline and writes the blocks'
disassembly at exit: the executed instructions are the sum over blocks of executions x
instructions, each classified once. A run of N repeats minus a run of none, divided by
the steps or frames, leaves out the set-up (decoding the images, loading the libraries).

The x86-64 binaries run the same way, as `-cpu qemu64` (no AVX: the dispatchers pick the
baseline kernels) and `-cpu Haswell` (AVX2 + FMA), so every count comes from one method.
The static side: objdump of the kernel objects (the controller's candidate loop, the ring
decoder's fits), generic for aarch64 (NEON is part of armv8-a), generic and avx2 for
x86-64, counting each function's vector and scalar floating-point arithmetic.

    python3 tools/arm64_insn_count.py --arm64-build build/arm64/cmake \\
        --sysroot build/arm64/sysroot --x86-build build/arm64/x86
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import tempfile
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
KERNEL_OBJ = "cpp/CMakeFiles/formation_core.dir/src/{}_{}.cpp.o"
KERNELS = {"controller_kernel": ("fill_plans", "score_plans"),
           "detector_kernel": ("fit_codes", "fit_codes_far")}
WORKLOADS = {"controller": "controller_steps", "detector": "detector_frames"}
FRAMES = sorted((REPO / "apps" / "config" / "sample_frames").glob("front_*.jpg"))
COUNTS = ("insns", "simd", "vector", "scalar", "fma")

# Floating-point arithmetic, the work of the candidate loop. aarch64: the first operand
# names the register kind (v = vector, s/d = scalar). x86: the suffix (ps/pd packed).
ARM_FP = re.compile(r"^f(add|sub|mul|div|sqrt|min|max|minnm|maxnm|n?mla|n?mls|n?madd|n?msub|"
                    r"abs|neg|recpe|recps|rsqrte|rsqrts|rintm|rintn|rintz|cvtzs|cvtms|cmgt|cmge|"
                    r"cmeq)$")
ARM_FMA = re.compile(r"^f(n?mla|n?mls|n?madd|n?msub)$")
X86_FP = re.compile(r"^v?(add|sub|mul|div|sqrt|min|max|fn?madd\d+|fn?msub\d+|round|cvtt?)"
                    r"(p|s)(s|d)$")
X86_FMA = re.compile(r"^vfn?m(add|sub)\d+")


def classify(arch: str, mnemonic: str, operands: str) -> str | None:
    """'vector', 'scalar' or None (not FP arithmetic)."""
    if arch == "aarch64":
        if not ARM_FP.match(mnemonic):
            return None
        return "vector" if operands.lstrip().startswith("v") else "scalar"
    m = X86_FP.match(mnemonic)
    if not m:
        return None
    return "vector" if m.group(2) == "p" else "scalar"


def is_fma(arch: str, mnemonic: str) -> bool:
    return bool((ARM_FMA if arch == "aarch64" else X86_FMA).match(mnemonic))


ARM_SIMD = re.compile(r"\bv\d+\.\d*[bhsd]\b")
X86_YMM = re.compile(r"\b%?ymm\d+")
X86_XMM = re.compile(r"\b%?xmm\d+")


def is_simd(arch: str, mnemonic: str, operands: str) -> bool:
    """An instruction on vector registers in vector form (not a scalar on their low lane)."""
    if arch == "aarch64":
        return bool(ARM_SIMD.search(operands))
    if X86_YMM.search(operands):
        return True
    return bool(X86_XMM.search(operands)) and not (
        mnemonic.endswith(("ss", "sd", "si", "si2sd", "si2ss")) or mnemonic.startswith(("cvt", "vcvt"))
        or mnemonic.lstrip("v") in ("ucomiss", "comiss", "movd", "movq"))


def count_insn(c: Counter, arch: str, mnemonic: str, operands: str) -> None:
    c["insns"] += 1
    c["simd"] += is_simd(arch, mnemonic, operands)
    kind = classify(arch, mnemonic, operands)
    if kind:
        c[kind] += 1
        c["fma"] += is_fma(arch, mnemonic)


PLUGIN_SRC = REPO / "tools" / "arm64_insn_plugin.c"
_plugin: list[str] = []


def plugin(tmp: str) -> str:
    """tools/arm64_insn_plugin.c built with the host's cc, once per run."""
    if not _plugin:
        so = os.path.join(tmp, "arm64_insn_plugin.so")
        subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", so, str(PLUGIN_SRC)], check=True)
        _plugin.append(so)
    return _plugin[0]


def qemu_count(arch: str, argv: list[str], tmp: str) -> tuple[Counter, str]:
    """Runs argv (qemu first) with the block-counting plugin; returns the executed totals
    (insns, simd, vector, scalar, fma) and the program's stdout. Each translated block's
    instructions are classified once and weighted by its executions."""
    out = os.path.join(tmp, "blocks.txt")
    proc = subprocess.run(argv[:1] + ["-plugin", f"{plugin(tmp)},out={out}"] + argv[1:],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {proc.stderr[-400:]}")
    total: Counter = Counter()
    cache: dict[str, Counter] = {}
    n = 0
    with open(out, errors="replace") as f:
        for line in f:
            if line.startswith("B "):
                n = int(line.split()[2])
                continue
            c = cache.get(line)
            if c is None:
                mnemonic, _, operands = line[2:].strip().partition(" ")
                c = cache[line] = Counter()
                count_insn(c, arch, mnemonic, operands)
            for k, v in c.items():
                total[k] += n * v
    os.remove(out)
    return total, proc.stdout


def workload_args(name: str, n: int) -> list[str]:
    if name == "controller":
        return [str(n)]
    cfg = REPO / "apps" / "config"
    return [str(cfg / "camera_front.yaml"), str(cfg / "mark.json"), str(n)] + [str(f) for f in FRAMES]


def kernel_of(text: str) -> str:
    """The variants a workload printed: 'kernel X steps ...' or 'kernels A, B, C; frames ...'."""
    if text.startswith("kernel "):
        return text.split()[1]
    if text.startswith("kernels "):
        return text[len("kernels "):].split(";")[0]
    return "?"


def per_unit(arch: str, qemu: list[str], build: Path, name: str, n: int, tmp: str) -> dict:
    """Executed counts per controller step or per detected frame: a run of n repeats minus
    a run of none (the set-up), divided by the units done."""
    exe = str(build / "bench" / WORKLOADS[name])
    base, _ = qemu_count(arch, qemu + [exe] + workload_args(name, 0), tmp)
    run, text = qemu_count(arch, qemu + [exe] + workload_args(name, n), tmp)
    units = n * (1 if name == "controller" else len(FRAMES))
    return {"kernel": kernel_of(text), "reads": parse_reads(text),
            **{k: (run[k] - base[k]) / units for k in COUNTS}}


def parse_reads(text: str) -> list[tuple]:
    """detector_frames' reads of its last pass: (image, id, distance, bearing, azimuth, quality)."""
    reads = []
    for line in text.splitlines()[1:]:
        image, _, rest = line.partition(": id ")
        f = rest.split()
        if len(f) == 9:
            reads.append((Path(image).name, int(f[0]), *(float(x) for x in f[2::2])))
    return reads


def read_differences(rows: list[tuple]) -> list[str]:
    """Each detector row's reads against the last row's (x86-64 with AVX2, when there)."""
    det = [(name, cpu, r["reads"]) for work, name, cpu, r in rows if work == "detector"]
    ref_name, ref_cpu, ref = det[-1]
    lines = []
    for name, cpu, reads in det[:-1]:
        if [(x[0], x[1]) for x in reads] != [(x[0], x[1]) for x in ref]:
            lines.append(f"- {name} ({cpu}): other marks or IDs than {ref_name} ({ref_cpu})")
            continue
        diff = [max((abs(a[k] - b[k]) for a, b in zip(reads, ref)), default=0.0) for k in (2, 3, 4, 5)]
        same = sum(a == b for a, b in zip(reads, ref))
        lines.append(f"- {name} ({cpu}) against {ref_name} ({ref_cpu}): the same {len(ref)} marks and IDs, "
                     f"{same} reads identical to the bit; largest differences: distance {diff[0] * 1e3:.3g} mm, "
                     f"bearing {diff[1] * 180 / 3.141592653589793:.3g} deg, azimuth "
                     f"{diff[2] * 180 / 3.141592653589793:.3g} deg, quality {diff[3]:.3g}")
    return lines


def static_counts(arch: str, objdump: str, obj: Path, funcs: tuple, suffix: str) -> dict:
    """Instructions and FP arithmetic (vector/scalar/fma) per kernel function of obj."""
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", "-C", str(obj)], check=True,
                          capture_output=True, text=True).stdout
    res: dict = {f: Counter() for f in funcs}
    func = None
    for line in text.splitlines():
        head = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if head:
            func = next((f for f in funcs if f"::{f}_{suffix}(" in head.group(1)), None)
            continue
        ins = re.match(r"^\s+[0-9a-f]+:\s+([a-z][\w.]*)\s*(.*)$", line)
        if func and ins:
            count_insn(res[func], arch, ins.group(1), ins.group(2))
    return res


def tool_version(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True).stdout.splitlines()[0].strip()
    except (OSError, IndexError):
        return "?"


def write_report(out: Path, rows: list[tuple], statics: list[tuple], args, versions: list[str]):
    lines = [
        "# Instructions per controller step and per detected frame: aarch64 and x86-64",
        "",
        "Made by `tools/arm64_insn_count.py` (run by `bash tools/arm64.sh count`); do not edit by",
        "hand. Counted under qemu-user (executed translated blocks x their length): a run of the",
        "workload minus a run with no repeats (its set-up), divided by the steps or frames done.",
        f"controller: the default controller (refined, 21 x 21, m = 10), {args.steps} steps of",
        f"bench/controller_steps.cpp. detector: bench/detector_frames.cpp, {args.repeats} pass(es) over",
        f"the {len(FRAMES)} VGA frames of apps/config/sample_frames. FP vector / scalar: floating-point",
        "arithmetic on NEON `v` registers or x86 packed `ps`/`pd`, and scalar. SIMD: every",
        "instruction on vector registers in vector form (NEON `vN.T`; x86 `ymm`, or `xmm` outside",
        "the scalar `ss`/`sd` forms), integer work included; x86's also counts the SSE moves and",
        "logic that compilers use on scalars in `xmm` registers, so compare it within one ISA.",
        "",
        "| workload | binary | qemu CPU | kernels | instructions | SIMD | FP vector | FP scalar | FMA |",
        "|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for work, name, cpu, r in rows:
        unit = "step" if work == "controller" else "frame"
        lines.append(f"| {work} (per {unit}) | {name} | {cpu} | {r['kernel']} | {r['insns']:,.0f} | "
                     f"{r['simd']:,.0f} | {r['vector']:,.0f} | {r['scalar']:,.0f} | {r['fma']:,.0f} |")
    lines += [
        "",
        "Static code of the hot loops (objdump of the kernel objects: the controller's candidate",
        "loop, the ring decoder's codeword fits):",
        "",
        "| object | function | instructions | SIMD | FP vector | FP scalar | FMA |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for name, res in statics:
        for f, c in res.items():
            lines.append(f"| {name} | {f} | {c['insns']} | {c['simd']} | {c['vector']} | {c['scalar']} | "
                         f"{c['fma']} |")
    if any(work == "detector" for work, *_ in rows):
        lines += ["", "The detector's reads of the last pass over the frames (bench/detector_frames.cpp prints",
                  "them in full precision):", ""] + read_differences(rows)
    lines += ["", "Tools: " + "; ".join(versions), ""]
    out.write_text("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--arm64-build", type=Path, required=True)
    ap.add_argument("--sysroot", type=Path, required=True)
    ap.add_argument("--x86-build", type=Path, help="a native build with bench/controller_steps "
                    "and bench/detector_frames")
    ap.add_argument("--steps", type=int, default=40, help="controller steps (default 40)")
    ap.add_argument("--repeats", type=int, default=1, help="detector passes over the frames (default 1)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "arm64.md")
    args = ap.parse_args(argv)
    n = {"controller": args.steps, "detector": args.repeats}

    rows, statics = [], []
    arm_qemu = ["qemu-aarch64", "-L", str(args.sysroot)]
    with tempfile.TemporaryDirectory() as tmp:
        for work in WORKLOADS:
            rows.append((work, "aarch64", "max",
                         per_unit("aarch64", arm_qemu, args.arm64_build, work, n[work], tmp)))
            if args.x86_build:
                for cpu in ("qemu64", "Haswell"):
                    rows.append((work, "x86-64", cpu, per_unit("x86_64", ["qemu-x86_64", "-cpu", cpu],
                                                               args.x86_build, work, n[work], tmp)))
    for obj, funcs in KERNELS.items():
        statics.append((f"aarch64 {obj}_generic (-O3, armv8-a)", static_counts(
            "aarch64", "aarch64-linux-gnu-objdump", args.arm64_build / KERNEL_OBJ.format(obj, "generic"),
            funcs, "generic")))
        if args.x86_build:
            for variant in ("generic", "avx2"):
                statics.append((f"x86-64 {obj}_{variant}", static_counts(
                    "x86_64", "objdump", args.x86_build / KERNEL_OBJ.format(obj, variant), funcs, variant)))
    versions = [tool_version(["qemu-aarch64", "--version"]),
                tool_version(["aarch64-linux-gnu-g++", "--version"]), tool_version(["g++", "--version"])]
    write_report(args.out, rows, statics, args, versions)
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
