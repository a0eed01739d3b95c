"""Section 12 of benchmarks/RESULTS.md: instructions per controller call on the target.

    python benchmarks/firmware.py        (make bench runs it)

Each model's float controller is built for QEMU's mps2-an386 (Cortex-M4F) with
benchmarks/firmware_cost.c and run with ``-icount shift=0`` (one instruction per virtual
nanosecond); the SysTick timer counts the instructions of 60 calls between sampling instants
and of 60 calls that sample (each after reset()), calibrated on a loop of known length.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from sections import replace_section  # noqa: E402

from gradflow_codegen.codegen.pipeline import generate  # noqa: E402

MODELS = ("unicycle_stabilize", "car_stabilize", "car_mujoco", "diffdrive", "car_trailer_park",
          "truck_trailer")
#: The models whose controller samples adaptively (controller.sampling: adaptive): their
#: "at a sample" includes the prediction of every candidate interval.
ADAPTIVE = ("car_mujoco", "truck_trailer")
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
       "-DGRADFLOW_REAL=float"]
#: The issue's goals on the M4F: (between samples, at a sample).
GOALS = {"unicycle_stabilize": (450, 2500), "car_stabilize": (1200, 4000)}
CALLS = 60


def measure(name: str, scratch: Path) -> tuple[float, float]:
    model, result = generate(str(ROOT / "models" / f"{name}.yaml"), scratch / "packages")
    folder = Path(result.path)
    x0 = "{" + ", ".join(repr(float(v)) for v in model.simulation.x0) + "}"
    elf = scratch / f"{name}-cost.elf"
    subprocess.run(["arm-none-eabi-gcc", *M4F, "-O2", "-std=c99", f"-DMODEL={name}",
                    f"-DUPPER={name.upper()}", f"-DHEADER=\"{name}_controller.h\"",
                    f"-DX0={x0}", f"-I{folder}", "--specs=rdimon.specs", "-T",
                    str(ROOT / "examples" / "firmware" / "mps2" / "mps2.ld"),
                    str(ROOT / "examples" / "firmware" / "mps2" / "startup.c"),
                    str(HERE / "firmware_cost.c"), str(folder / f"{name}_controller.c"),
                    "-o", str(elf), "-lm"], check=True)
    out = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting",
                          "-icount", "shift=0", "-kernel", str(elf)], capture_output=True,
                         text=True, timeout=120, check=True).stdout
    values = dict(line.split() for line in out.splitlines() if line.strip())
    per_count = float(values["calibration"])
    return (int(values["between"]) * per_count / CALLS,
            int(values["sample"]) * per_count / CALLS)


def main() -> None:
    if not (shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")):
        print("arm-none-eabi-gcc or qemu-system-arm missing: section 12 not measured")
        return
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for name in MODELS:
            between, sample = measure(name, Path(scratch))
            goal = GOALS.get(name)
            met = "" if goal is None else \
                f"{goal[0]:,} / {goal[1]:,}: {'met' if between <= goal[0] and sample <= goal[1] else 'not met'}"
            sampling = "adaptive" if name in ADAPTIVE else "fixed"
            rows.append(f"| {name} | {sampling} | {between:,.0f} | {sample:,.0f} | {met} |")
            print(rows[-1], flush=True)
    body = ["## 12. The controller on a Cortex-M4F: instructions per call", "",
            "`benchmarks/firmware.py`: float builds (-O2) on QEMU's mps2-an386 with "
            "`-icount shift=0`, counted by SysTick (calibrated: 40 instructions per count), "
            f"averaged over {CALLS} calls of `<name>_controller_tick` (the tick clock: no "
            "double arithmetic per call). Before the tick clock (the double clock of "
            "`controller_step`): unicycle 1,414 between samples and 3,099 at a sample, car "
            "4,009 and 5,195. The templated C before the static C of issue 32 (same law, "
            "between / at a sample): unicycle 339 / 1,230, car 681 / 2,120, car_mujoco "
            "553 / 3,064, diffdrive 413 / 2,683, car_trailer_park 1,149 / 3,070.", "",
            "Adaptive sampling (issue 33) predicts every candidate interval at each sampling "
            "instant (7 candidates of the package's substeps RK4 steps each): its cost at a "
            "sample is that of 7 intervals of the loop, paid once per interval.", "",
            "| model | sampling | between samples | at a sample | goal (between / at a "
            "sample) |",
            "|---|---|---|---|---|", *rows, ""]
    print(replace_section("firmware", "\n".join(body)))


if __name__ == "__main__":
    main()
