"""Parameters the estimator reads (ArduPilot EK3_* names where EKF3 has the concept, EK_* for ours).

Process-noise figures keep EKF3's meaning: EKF3 adds (dt * NSE)^2 to the delta-angle / delta-velocity
variance each step of its fixed ~10 ms update, i.e. NSE is the one-sigma of the rate (or acceleration)
averaged over 10 ms. We run at EK_PREDICT_HZ, so ekf.py scales the variance by dt * 0.01 s to keep
each figure independent of the prediction rate (white noise density = NSE * sqrt(0.01 s)).

Defaults are tuned to a BlueROV2-class sensor set (MPU-9250 class IMU, Bar30, A50 DVL, UGPS):
tighter than EKF3's copter defaults because the vehicle is slow and the sensors are better than a
vibrating multirotor's. Gates are ArduPilot's: percent of one sigma (300 = 3 sigma), minimum 100.
"""
from autopilot.params.definition import ParamDef, ParamType

_R = ParamType.REAL32
_I = ParamType.INT16

PARAMS = (
    # Prediction (process noise), EKF3 names and units.
    ParamDef(name="EK3_GYRO_P_NSE", type=_R, default=0.003, min=0.0001, max=0.5, units="rad/s",
             description="Gyro rate process noise: one sigma of the body rate averaged over 10 ms (EKF3 meaning)"),
    ParamDef(name="EK3_ACC_P_NSE", type=_R, default=0.05, min=0.001, max=10.0, units="m/s/s",
             description="Accelerometer process noise: one sigma of the specific force averaged over 10 ms (EKF3 "
                         "meaning)"),
    ParamDef(name="EK3_GBIAS_P_NSE", type=_R, default=5.0e-4, min=0.0, max=0.01, units="rad/s/s",
             description="Gyro bias random walk: growth of the gyro bias uncertainty (density = NSE * 0.1 sqrt(s))"),
    ParamDef(name="EK3_ABIAS_P_NSE", type=_R, default=0.06, min=0.0, max=0.5, units="m/s/s/s",
             description="Accelerometer bias random walk: growth of the accelerometer bias uncertainty (density = "
                         "NSE * 0.1 sqrt(s); 0.06 covers the ADIS16448-class 6e-3 m/s^3/sqrt(Hz))"),
    ParamDef(name="EK_PREDICT_HZ", type=_R, default=50.0, min=5.0, max=400.0, units="Hz",
             description="Prediction rate: IMU delta angles and velocities are accumulated and the filter predicts "
                         "at this rate (at most the IMU rate); lower is cheaper"),
    # Measurements.
    ParamDef(name="EK3_ALT_M_NSE", type=_R, default=0.02, min=0.001, max=5.0, units="m",
             description="Depth (pressure sensor) measurement noise, one sigma"),
    ParamDef(name="EK_DVL_M_NSE", type=_R, default=0.02, min=0.001, max=2.0, units="m/s",
             description="DVL body velocity measurement noise per axis, one sigma"),
    ParamDef(name="EK3_POSNE_M_NSE", type=_R, default=0.5, min=0.05, max=50.0, units="m",
             description="Acoustic position fix horizontal noise, one sigma; the device's own accuracy is used when "
                         "larger"),
    ParamDef(name="EK3_YAW_M_NSE", type=_R, default=0.05, min=0.01, max=1.0, units="rad",
             description="Magnetometer heading (yaw) measurement noise, one sigma"),
    # Fusion decimation: EKF3 takes a reading of each sensor at most every sensorIntervalMin_ms (50 ms); here it is
    # a figure per sensor. Readings arriving sooner are dropped, not queued. Each fusion costs a gated update
    # (kernels.gated_update, ~5 us; ~35 us as filterpy's numpy update when these figures were chosen). Measured
    # (ALT_HOLD 60 s under 0.3 m/s current, seeds 1 and 2): depth and compass at 0.05 / 0.1 / 0.2 s give max depth
    # errors 0.015 / 0.016 / 0.017 m and max heading errors 1.2 / 1.6 / 1.6 deg, closed-loop estimate RMS
    # unchanged; 0.1 s halves their cost and keeps a margin on the 2 deg heading hold.
    ParamDef(name="EK_HGT_INTV", type=_R, default=0.1, min=0.0, max=1.0, units="s",
             description="Depth (pressure) readings are fused at most this often; 0 fuses every reading"),
    ParamDef(name="EK_DVL_INTV", type=_R, default=0.05, min=0.0, max=1.0, units="s",
             description="DVL velocity readings are fused at most this often; 0 fuses every reading"),
    ParamDef(name="EK_YAW_INTV", type=_R, default=0.1, min=0.0, max=1.0, units="s",
             description="Magnetometer heading readings are fused at most this often; 0 fuses every reading"),
    # Innovation gates (EKF3: test ratio = innovation^2 / ((gate/100)^2 * innovation variance)).
    ParamDef(name="EK3_VEL_I_GATE", type=_I, default=500, min=100, max=1000, units="",
             description="DVL velocity innovation gate in percent of one sigma (500 = 5 sigma)"),
    ParamDef(name="EK3_POS_I_GATE", type=_I, default=500, min=100, max=1000, units="",
             description="Position fix innovation gate in percent of one sigma"),
    ParamDef(name="EK3_HGT_I_GATE", type=_I, default=500, min=100, max=1000, units="",
             description="Depth innovation gate in percent of one sigma"),
    ParamDef(name="EK3_YAW_I_GATE", type=_I, default=300, min=100, max=1000, units="",
             description="Magnetometer heading innovation gate in percent of one sigma"),
    # Health flags.
    ParamDef(name="EK_POS_STD_MAX", type=_R, default=2.0, min=0.1, max=100.0, units="m",
             description="Horizontal position is good (position modes allowed) while its one sigma is below this"),
    ParamDef(name="EK_POS_TMO", type=_R, default=5.0, min=0.5, max=60.0, units="s",
             description="Velocity and horizontal position count as aided for this long after the last DVL or fix "
                         "fusion"),
    ParamDef(name="EK_HGT_TMO", type=_R, default=1.0, min=0.1, max=30.0, units="s",
             description="Depth is good for this long after the last depth fusion"),
    # Sensor references (ArduPilot's AP_Baro and AP_Compass names).
    ParamDef(name="BARO1_GND_PRESS", type=_R, default=101300.0, min=50000.0, max=120000.0, units="Pa",
             description="Pressure at the surface (zero depth); depth = (P - BARO1_GND_PRESS) / (9800 BARO_SPEC_GRAV)"),
    ParamDef(name="COMPASS_DEC", type=_R, default=0.05236, min=-3.142, max=3.142, units="rad",
             description="Magnetic declination: angle from true north to magnetic north, positive east. Default: 3 "
                         "deg E, the simulated site's (northern mid-latitudes); set it for the place you dive"),
)
