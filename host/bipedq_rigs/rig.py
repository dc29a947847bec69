"""FaultRig: the HIL rig (bipedq.hil.HilRig) with its link through the fault proxy, for the tests
and benchmarks that cut power, inject garbage and upload through a lossy link."""
from __future__ import annotations

import time

from bipedq.hil import HilRig
from bipedq_rigs.faultproxy import FaultProxy, FaultSpec

# Link settings of an upload through the fault proxy: at 1%, HELLO (before any round trip is
# measured) needs many tries; delays of up to 5 ms per byte.
FAULT_TIMEOUT_S, FAULT_RETRIES, FAULT_DELAY_MAX_S = 0.15, 20, 0.005


class FaultRig(HilRig):
    """HilRig whose bridge is a FaultProxy (faults to_firmware and to_host, from fault_seed).

    with FaultRig("native", to_host=FaultSpec(drop=0.01)) as rig:
        rig.power_cut(); rig.power_on()
    """

    def __init__(self, *args, to_firmware: FaultSpec | None = None, to_host: FaultSpec | None = None,
                 fault_seed: int = 0, **kwargs):
        super().__init__(*args, **kwargs)
        self._faults = (to_firmware, to_host, fault_seed)

    def _make_bridge(self, firmware_fd: int, host_fd: int) -> FaultProxy:
        to_fw, to_host, fault_seed = self._faults
        return FaultProxy(firmware_fd, host_fd, to_b=to_host, to_a=to_fw, seed=fault_seed)

    @property
    def proxy(self) -> FaultProxy:
        return self.bridge

    def power_cut(self) -> None:
        """The firmware killed where it stands (its flash file is what a power cut leaves)."""
        self.firmware.kill()

    def inject_garbage(self, data: bytes) -> None:
        """Bytes straight onto the firmware's host link (past the proxy's faults)."""
        self.proxy.inject_to_a(data)

    def set_faults(self, to_firmware: FaultSpec | None = None, to_host: FaultSpec | None = None) -> None:
        self.proxy.set_faults(to_b=to_host, to_a=to_firmware)

    def faulty_upload(self, p: float, table: bytes, time_limit_s: float | None = None) -> tuple[str, dict, float]:
        """Upload `table` with every fault at per-byte probability p each way (delays up to
        FAULT_DELAY_MAX_S) and return ('completed' or 'failed: why', the link's transfer stats,
        seconds). The faults stay on; set_faults() clears them."""
        from bipedq.link.client import LinkError
        spec = FaultSpec.uniform(p, FAULT_DELAY_MAX_S)
        self.set_faults(to_firmware=spec, to_host=spec)
        started = time.monotonic()
        link = self.link(timeout_s=FAULT_TIMEOUT_S, retries=FAULT_RETRIES)
        try:
            link.upload_table(table, time_limit_s=time_limit_s)
            outcome = "completed"
        except LinkError as e:
            outcome = f"failed: {e}"
        finally:
            link.close()
        return outcome, link.transfer_stats, time.monotonic() - started
