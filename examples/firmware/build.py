"""Build (and run) a model's controller for QEMU's Arm MPS2 board mps2-an386: the generated
controller in float on a Cortex-M4F, closing the loop on the model's own kinematics
integrated on the target (plant_loop.c).

    python examples/firmware/build.py MODEL.yaml [-o OUTDIR] [--run] [--t-final T]
    make firmware MODEL=models/car_mujoco.yaml

writes OUTDIR/<name>-m4f.elf (default OUTDIR: build/firmware) with Debian's
gcc-arm-none-eabi and newlib (semihosting: --specs=rdimon.specs); --run runs it under
qemu-system-arm -M mps2-an386 -semihosting and prints what it printed.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
       "-DGRADFLOW_REAL=float"]


def plant_header(model, rate: int, t_final: float, printed: int) -> str:
    """The model's kinematics xdot = sum_k f_k(x) u_k in C (sympy's printer, the default
    parameters substituted: independent of the generated code), x0 and the tick rate."""
    import sympy

    x = [sympy.Symbol(f"x[{i}]") for i in range(model.n)]  # printed as array elements
    u = [sympy.Symbol(f"u[{k}]") for k in range(model.m)]
    substitution = {symbol: x[i] for i, symbol in enumerate(model.state_symbols)}
    substitution.update({symbol: value for symbol, (_, value)
                         in zip(model.parameter_symbols, model.plant.parameters)})
    lines = [f"#define PLANT_N {model.n}", f"#define PLANT_M {model.m}",
             f"#define PLANT_RATE {rate}", f"#define PLANT_TICKS {int(rate * t_final)}L",
             f"#define PLANT_PRINTED {printed}L",
             f"static const double PLANT_X0[{model.n}] = {{ "
             + ", ".join(repr(float(v)) for v in model.simulation.x0) + " };",
             "static void plant(const double* x, const double* u, double* xdot) {"]
    for i in range(model.n):
        rate_i = sympy.sympify(sum(field[i] * u[k]
                                   for k, field in enumerate(model.plant.vector_fields)))
        lines.append(f"  xdot[{i}] = {sympy.ccode(rate_i.xreplace(substitution))};")
    return "\n".join(lines + ["}", ""])


def build(model_path: str, outdir: Path, rate: int = 1000, t_final: float | None = None,
          printed: int = 0):
    """(the ELF of the model's controller and plant loop, the generated package)."""
    sys.path.insert(0, str(ROOT))
    from gradflow_codegen.codegen.pipeline import generate, import_package

    compiler = shutil.which("arm-none-eabi-gcc")
    if compiler is None:
        raise SystemExit("arm-none-eabi-gcc is missing: apt-get install gcc-arm-none-eabi "
                         "libnewlib-arm-none-eabi (make cross-compiler does it as root)")
    model, result = generate(model_path, outdir / "packages")
    package = import_package(result.path)
    horizon = model.simulation.t_final - model.simulation.t0 if t_final is None else t_final
    (outdir / f"{model.name}-plant.h").write_text(plant_header(model, rate, horizon, printed))
    folder = Path(result.path)
    elf = outdir / f"{model.name}-m4f.elf"
    subprocess.run([compiler, *M4F, "-O2", "-std=c99", f"-DAPI(f)={model.name}##f",
                    f"-DCONSTANT(f)={model.name.upper()}##f",
                    f"-DHEADER=\"{model.name}_controller.h\"",
                    f"-DPLANT=\"{model.name}-plant.h\"", f"-I{folder}", f"-I{outdir}",
                    "--specs=rdimon.specs", "-T", str(HERE / "mps2" / "mps2.ld"),
                    str(HERE / "mps2" / "startup.c"), str(HERE / "plant_loop.c"),
                    str(folder / f"{model.name}_controller.c"), "-o", str(elf), "-lm"],
                   check=True)
    return elf, package


def run(elf: Path, timeout: float = 300) -> str:
    """What the program printed under qemu-system-arm -M mps2-an386 -semihosting."""
    qemu = shutil.which("qemu-system-arm")
    if qemu is None:
        raise SystemExit("qemu-system-arm is missing: apt-get install qemu-system-arm")
    done = subprocess.run([qemu, "-M", "mps2-an386", "-nographic", "-semihosting", "-kernel",
                           str(elf)], capture_output=True, text=True, timeout=timeout,
                          check=True)
    return done.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("-o", "--outdir", default=str(ROOT / "build" / "firmware"))
    parser.add_argument("--run", action="store_true", help="run it under QEMU")
    parser.add_argument("--t-final", type=float, dest="t_final")
    args = parser.parse_args(argv)
    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    elf, _ = build(args.model, outdir, t_final=args.t_final)
    print(f"wrote {elf}")
    if args.run:
        print(run(elf), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
