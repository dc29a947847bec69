"""Test rigs: what hil_tests/ and `bipedq bench` use to break the robot's link and flash on
purpose, kept out of the product package (bipedq) that users run.

| module | what |
|---|---|
| faultproxy | a byte bridge that drops, corrupts, duplicates and delays bytes (FaultSpec per way) |
| rig | FaultRig: bipedq.hil.HilRig with the fault proxy, power cuts, garbage and faulty uploads |
| cm530_power_cuts | power cuts at each flash-controller operation of an upload, on the emulated CM-530 |

It depends on bipedq (the rig it extends, the link client) and the simulators; nothing in
bipedq, sim2d, sim3d or cm530emu imports it.
"""
