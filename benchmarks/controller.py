"""The firmware controller: code size per shipped model for two Cortex-M builds, the size of
its state, and the cost of one call on this machine (C only, no Python).

Writes its section of benchmarks/RESULTS.md (between the markers below), so it can run on
its own: ``python benchmarks/controller.py`` (``make bench`` runs it after run.py).
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from sections import replace_section  # noqa: E402  (benchmarks/ is the script's folder)

from gradflow_codegen.codegen.pipeline import generate  # noqa: E402

M4 = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
      "-DGRADFLOW_REAL=float"]
M7 = ["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"]


def sizes(arm: str, flags: list[str], package: Path, scratch: Path) -> tuple[int, int, int]:
    """(.text, .bss of the controller object, bytes of one controller struct) at -O2."""
    name = package.name
    obj = scratch / f"{name}.o"
    subprocess.run([arm, *flags, "-O2", "-c", str(package / f"{name}_controller.c"), "-o",
                    str(obj)], check=True)
    instance = scratch / "instance.c"
    instance.write_text(f'#include "{name}_controller.h"\n{name}_controller instance;\n')
    instance_obj = scratch / "instance.o"
    subprocess.run([arm, *flags, "-O2", f"-I{package}", "-fno-common", "-c", str(instance),
                    "-o", str(instance_obj)], check=True)
    text, _, bss = _size(obj)
    return text, bss, _size(instance_obj)[2]


def _size(obj: Path) -> tuple[int, int, int]:
    output = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True,
                            check=True).stdout.splitlines()[1].split()
    return int(output[0]), int(output[1]), int(output[2])


def ns_per_call(package: Path, scratch: Path, tick: float, model) -> float:
    name = package.name
    binary = scratch / f"timing-{name}"
    subprocess.run(["gcc", "-O2", "-std=c99", f"-DMODEL={name}",
                    f"-DHEADER=\"{name}_controller.h\"", f"-I{package}",
                    str(HERE / "controller_timing.c"), str(package / f"{name}_controller.c"),
                    "-o", str(binary), "-lm"], check=True)
    runs = []
    for _ in range(7):
        arguments = [repr(tick), "200000", str(len(model.plant.parameters)),
                     *(repr(value) for _, value in model.plant.parameters),
                     *map(repr, model.simulation.x0)]
        out = subprocess.run(["taskset", "-c", "0", str(binary), *arguments],
                             capture_output=True, text=True, check=True).stdout
        runs.append(float(out.split()[1]))
    return statistics.median(runs)


def section() -> str:
    arm = shutil.which("arm-none-eabi-gcc")
    if arm is None:
        return "arm-none-eabi-gcc is missing: `make cross-compiler` installs it.\n"
    lines = ["## 7. The firmware controller (`<name>_controller.c`, -O2)", "",
             "Cortex-M4F builds in float (`-DGRADFLOW_REAL=float`), Cortex-M7 in double. `.bss` "
             "is the object's own static data (none: all state is in the caller's struct, "
             "whose size is the last columns). Host timings: one `controller_step` on this "
             "machine, median of 7 runs of 200,000 calls, pinned to one core; at 2 ms ticks "
             "1 call in 50 samples a (eps = 0.1), at 100 ms ticks every call does.", "",
             "| model | M4F .text | M4F .bss | M4F struct | M7 .text | M7 .bss | M7 struct | "
             "ns/call (2 ms ticks) | ns/call (every call samples) |",
             "|---|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        for index, model in enumerate(sorted((ROOT / "models").glob("*.yaml"))):
            out = scratch / f"out{index}"
            out.mkdir()
            loaded, result = generate(str(model), out)
            package = result.path
            m4 = sizes(arm, M4, package, scratch)
            m7 = sizes(arm, M7, package, scratch)
            fast = ns_per_call(package, scratch, 0.002, loaded)
            slow = ns_per_call(package, scratch, 0.1, loaded)
            lines.append(f"| {package.name} | {m4[0]} | {m4[1]} | {m4[2]} | {m7[0]} | {m7[1]} | "
                         f"{m7[2]} | {fast:.0f} | {slow:.0f} |")
    lines += ["", "Instructions per call measured on an emulated Cortex-M4F: section 12 "
              "(`benchmarks/firmware.py`)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    print(replace_section("controller", section()))


if __name__ == "__main__":
    main()
