"""Files in and out: BVH (read, write, rigs), IMU recordings (the contract, column maps,
plausibility checks, calibration)."""
