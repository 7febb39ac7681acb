"""An exported policy compiled and run: on the host through ``ctypes`` (the equivalence tests
and the closed loop), and for the Crazyflie's Cortex-M4 with the firmware's flags (its size,
and its instructions counted in an emulator).

| build | compiler and flags | what it is for |
|---|---|---|
| host | ``gcc -std=c99 -O2 -ffp-contract=off`` | :class:`HostPolicy`: batches by ctypes |
| target | ``arm-none-eabi-gcc``, :data:`ARM_FLAGS` | :func:`compile_arm`; :class:`ArmPolicy` |

``-ffp-contract=off`` on both: GCC would otherwise fuse a multiply and an add into one
rounding (an FMA), and the C would no longer round as numpy's float32 does.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quadsweep.firmware.app import CONTROLLER, MINIMAL_HEADERS
from quadsweep.firmware.export import CPolicy

HOST_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wdouble-promotion", "-Werror")
# The firmware's own flags for the STM32F405 (tools/make/... of crazyflie-firmware), and the
# standard it builds with.
ARM_FLAGS = (
    "-std=gnu11",
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfloat-abi=hard",
    "-mfpu=fpv4-sp-d16",
    "-Os",
    "-Wall",
    "-Wdouble-promotion",
    "-Werror",
    "-ffp-contract=off",
    "-ffunction-sections",
    "-fdata-sections",
)
ARM_GCC = "arm-none-eabi-gcc"
CLOCK_HZ = 168e6  # the STM32F405's

# Batches over the policy's one-vehicle API, for ctypes (not part of the firmware app).
HOST_HARNESS = """#include "qs_policy.h"
#include <stddef.h>
size_t qs_state_size(void) { return sizeof(qs_state_t); }
void qs_forward_batch(int n, const float *obs, float *action)
{
  for (int k = 0; k < n; k++) {
    qs_forward(obs + (size_t)k * QS_OBS_DIM, action + (size_t)k * 3);
  }
}
void qs_reset_batch(int n, qs_state_t *s)
{
  for (int k = 0; k < n; k++) {
    qs_reset(s + k);
  }
}
void qs_step_batch(int n, qs_state_t *s, const float *rate, const float *setpoint, const float *thrust,
                   float *cmd)
{
  for (int k = 0; k < n; k++) {
    qs_step(s + k, rate + 3 * k, setpoint + 3 * k, thrust[k], cmd + 3 * k);
  }
}
"""


class BuildError(RuntimeError):
    """A compiler refused generated code: a bug of the exporter (its message is the compiler's)."""


def _run(command: list[str], cwd: Path) -> str:
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise BuildError(f"{' '.join(command)}:\n{done.stderr}")
    return done.stdout


def write_sources(policy: CPolicy, directory: Path) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in policy.files.items():
        (directory / name).write_text(text)
    return directory


def _floats(a: np.ndarray):
    return np.ascontiguousarray(a, dtype=np.float32).ctypes.data_as(ctypes.POINTER(ctypes.c_float))


class HostPolicy:
    """The exported C, compiled for this machine and loaded through ctypes."""

    def __init__(self, policy: CPolicy, directory: Path | None = None):
        self.policy = policy
        self._tmp = None if directory else tempfile.TemporaryDirectory(prefix="qs-export-c-")
        d = write_sources(policy, Path(directory or self._tmp.name))
        (d / "qs_host.c").write_text(HOST_HARNESS)
        lib = d / "libqs_policy.so"
        _run(["gcc", *HOST_FLAGS, "-fPIC", "-shared", "-o", str(lib), "qs_policy.c", "qs_host.c", "-lm"], d)
        self.lib = ctypes.CDLL(str(lib))
        self.lib.qs_state_size.restype = ctypes.c_size_t
        self.state_size = int(self.lib.qs_state_size())

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """The network on obs [N, obs dim] -> actions [N, 3], before clipping and scaling."""
        obs = np.ascontiguousarray(obs, dtype=np.float32).reshape(-1, self.policy.obs_dim)
        out = np.empty((obs.shape[0], 3), dtype=np.float32)
        self.lib.qs_forward_batch(
            ctypes.c_int(obs.shape[0]), _floats(obs), out.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
        )
        return out

    def new_states(self, n: int) -> ctypes.Array:
        states = (ctypes.c_char * (self.state_size * n))()
        self.lib.qs_reset_batch(ctypes.c_int(n), states)
        return states

    def step(self, states, rate: np.ndarray, setpoint: np.ndarray, thrust: np.ndarray) -> np.ndarray:
        """One control step of N vehicles -> their commands [N, 3] (cmd_phi, cmd_theta, cmd_psi)."""
        n = rate.shape[0]
        cmd = np.empty((n, 3), dtype=np.float32)
        rate, setpoint, thrust = (np.ascontiguousarray(a, dtype=np.float32) for a in (rate, setpoint, thrust))
        self.lib.qs_step_batch(
            ctypes.c_int(n), states, _floats(rate), _floats(setpoint), _floats(thrust),
            cmd.ctypes.data_as(ctypes.POINTER(ctypes.c_float)),
        )  # fmt: skip
        return cmd


class CController:
    """A :class:`quadsweep.env.controllers.Controller` that flies the compiled C policy: the C
    computes the integrated error, the observation, the network and the command, as the
    firmware app would; the altitude loop gives the thrust, as in
    :class:`quadsweep.env.policy.PolicyController`."""

    def __init__(self, host: HostPolicy, altitude=None):
        from quadsweep.env.pid import AltitudePID

        self.host = host
        self.altitude = altitude if altitude is not None else AltitudePID("pid2")
        self.reset(1)

    def reset(self, n: int) -> None:
        self.altitude.reset(n)
        self.states = self.host.new_states(n)

    def __call__(self, inp) -> np.ndarray:
        from quadsweep.env.params import StateIndex

        rates = np.asarray(inp.state)[:, StateIndex.P : StateIndex.P + 3]
        cmd = self.host.step(self.states, rates, np.asarray(inp.query)[:, :3], np.asarray(inp.prev_thrust))
        out = self.altitude(inp)
        out[:, 1:] = cmd
        return out


# --- the target ---------------------------------------------------------------------------


class ArmSizes(NamedTuple):
    text: int  # code and read-only data (the weights): flash
    data: int  # initialised data: flash and RAM
    bss: int  # zeroed data: RAM

    @property
    def flash(self) -> int:
        return self.text + self.data

    @property
    def ram(self) -> int:
        return self.data + self.bss


def arm_available() -> bool:
    return shutil.which(ARM_GCC) is not None


def _size(path: Path, cwd: Path) -> ArmSizes:
    line = _run(["arm-none-eabi-size", str(path)], cwd).splitlines()[1].split()
    return ArmSizes(int(line[0]), int(line[1]), int(line[2]))


def compile_arm(policy: CPolicy, directory: Path) -> dict[str, ArmSizes]:
    """The policy and the app's controller compiled with the firmware's flags (the app against
    the minimal headers); each object's sizes."""
    d = write_sources(policy, directory)
    (d / "quadsweep_controller.c").write_text(CONTROLLER)
    inc = d / "minimal"
    inc.mkdir(exist_ok=True)
    for name, text in MINIMAL_HEADERS.items():
        (inc / name).write_text(text)
    sizes = {}
    for source in ("qs_policy.c", "quadsweep_controller.c"):
        obj = d / source.replace(".c", ".o")
        _run([ARM_GCC, *ARM_FLAGS, "-I", str(inc), "-I", str(d), "-c", source, "-o", str(obj)], d)
        sizes[source] = _size(obj, d)
    return sizes


LINKER_SCRIPT = """MEMORY { FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
         RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 128K }
ENTRY(qs_forward)
SECTIONS {
  .text : { KEEP(*(.text.qs_forward)) *(.text*) *(.rodata*) } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  .data : { *(.data*) } > RAM AT > FLASH
  .bss : { *(.bss*) *(COMMON) } > RAM
}
"""
_RETURN = 0x0FFF0000  # where the emulated call returns: a page with nothing on it
_STACK_TOP = 0x20020000 - 16


class ArmPolicy:
    """The policy's ``qs_forward`` for the Cortex-M4, linked with newlib's ``tanhf`` and run in
    unicorn's Thumb emulator with its FPU; counts the instructions of each call."""

    def __init__(self, policy: CPolicy, directory: Path):
        import unicorn
        from elftools.elf.elffile import ELFFile

        d = write_sources(policy, directory)
        (d / "link.ld").write_text(LINKER_SCRIPT)
        self.elf = d / "qs_policy.elf"
        _run(
            [ARM_GCC, *ARM_FLAGS, "-nostartfiles", "-specs=nosys.specs", "-Wl,--gc-sections", "-T", "link.ld",
             "-o", str(self.elf), "qs_policy.c", "-lm"],
            d,
        )  # fmt: skip
        self.policy = policy
        self.sizes = _size(self.elf, d)
        uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB)
        uc.mem_map(0x08000000, 1024 * 1024)
        uc.mem_map(0x20000000, 128 * 1024)
        uc.mem_map(_RETURN, 0x1000)
        with open(self.elf, "rb") as fh:
            elf = ELFFile(fh)
            for seg in elf.iter_segments():
                if seg["p_type"] == "PT_LOAD":
                    uc.mem_write(seg["p_vaddr"], seg.data())
            symbols = {s.name: s["st_value"] for s in elf.get_section_by_name(".symtab").iter_symbols()}
        # The FPU on: full access to CP10/CP11, then FPEXC.EN.
        cpacr = unicorn.arm_const.UC_ARM_REG_C1_C0_2
        uc.reg_write(cpacr, uc.reg_read(cpacr) | (0xF << 20))
        uc.reg_write(unicorn.arm_const.UC_ARM_REG_FPEXC, 0x40000000)
        self.uc = uc
        self.entry = symbols["qs_forward"] | 1
        self.buffers = 0x2001F000  # obs then action, below the stack
        self.instructions = 0

        def count(uc, address, size, user):
            self.instructions += 1

        uc.hook_add(unicorn.UC_HOOK_CODE, count)

    def forward(self, obs: np.ndarray) -> tuple[np.ndarray, int]:
        """The network on one observation -> (its action, the instructions it took)."""
        from unicorn.arm_const import UC_ARM_REG_LR, UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_SP

        obs = np.ascontiguousarray(obs, dtype=np.float32).ravel()
        out_at = self.buffers + 4 * obs.size
        self.uc.mem_write(self.buffers, obs.tobytes())
        self.uc.reg_write(UC_ARM_REG_R0, self.buffers)
        self.uc.reg_write(UC_ARM_REG_R1, out_at)
        self.uc.reg_write(UC_ARM_REG_SP, _STACK_TOP)
        self.uc.reg_write(UC_ARM_REG_LR, _RETURN | 1)
        self.instructions = 0
        self.uc.emu_start(self.entry, _RETURN)
        action = np.frombuffer(bytes(self.uc.mem_read(out_at, 12)), dtype=np.float32).copy()
        return action, self.instructions
