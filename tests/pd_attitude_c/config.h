#ifndef config_h
#define config_h

/* A PD attitude controller written as a user of the Reference FMUs' framework would: its own names
   (roll, roll_cmd, Mx, ...), its sample period Ts, outputs held between samples. */

#define MODEL_IDENTIFIER PdAttitude
#define INSTANTIATION_TOKEN "{6C1F3E0A-2B7D-4C55-9E1A-7D0B9C2F4E11}"

#define CO_SIMULATION

#define SET_FLOAT64

#define EVENT_UPDATE

#define FIXED_SOLVER_STEP 1e-3
#define DEFAULT_STOP_TIME 1

typedef enum {
    vr_time,
    vr_roll, vr_pitch, vr_yaw, vr_roll_rate, vr_pitch_rate, vr_yaw_rate,
    vr_roll_cmd, vr_pitch_cmd, vr_yaw_cmd, vr_yaw_rate_cmd, vr_yaw_acc_cmd,
    vr_Mx, vr_My, vr_Mz,
    vr_kp_roll, vr_kd_roll, vr_kp_pitch, vr_kd_pitch, vr_kp_yaw, vr_kd_yaw,
    vr_Jxx, vr_Jyy, vr_Jzz, vr_Ts,
    N_VARIABLES
} ValueReference;

typedef struct {
    double values[N_VARIABLES];  /* every Float64, by value reference */
} ModelData;

#endif /* config_h */
