#include "config.h"
#include "model.h"

#define V(name) (comp->modelData.values[vr_##name])
#define TWO_PI 6.283185307179586

Status setStartValues(ModelInstance *comp) {
    for (int i = 0; i < N_VARIABLES; i++) comp->modelData.values[i] = 0.0;
    V(kp_roll) = 36.0;  V(kd_roll) = 12.0;
    V(kp_pitch) = 36.0; V(kd_pitch) = 12.0;
    V(kp_yaw) = 36.0;   V(kd_yaw) = 12.0;
    V(Jxx) = 7.5e-3; V(Jyy) = 7.5e-3; V(Jzz) = 1.3e-2;
    V(Ts) = 1e-3;
    comp->isDirtyValues = true;
    return OK;
}

/* no libm: the FMU loads into hosts that do not link it */
static double absolute(double x) { return x < 0.0 ? -x : x; }

/* x wrapped to [-pi, pi] (x itself, to the bit, when it is already there) */
static double wrapped(double x) {
    long n = (long)(x / TWO_PI + (x >= 0.0 ? 0.5 : -0.5));
    return n == 0 ? x : x - (double)n * TWO_PI;
}

/* true at t = k Ts: the controller samples its inputs there and holds its torques until the next sample */
static bool onSample(ModelInstance *comp) {
    double k = comp->time / V(Ts);
    return absolute(k - (double)(long long)(k + 0.5)) < 1e-6;
}

Status calculateValues(ModelInstance *comp) {
    if (!(V(Ts) > 0.0)) {
        logError(comp, "Ts = %g s: the sample period must be > 0", V(Ts));
        return Error;
    }
    if (onSample(comp)) {
        double e_yaw = wrapped(V(yaw) - V(yaw_cmd));
        V(Mx) = V(Jxx) * (0.0 - V(kp_roll) * (V(roll) - V(roll_cmd)) - V(kd_roll) * (V(roll_rate) - 0.0));
        V(My) = V(Jyy) * (0.0 - V(kp_pitch) * (V(pitch) - V(pitch_cmd)) - V(kd_pitch) * (V(pitch_rate) - 0.0));
        V(Mz) = V(Jzz) * (V(yaw_acc_cmd) - V(kp_yaw) * e_yaw - V(kd_yaw) * (V(yaw_rate) - V(yaw_rate_cmd)));
    }
    comp->isDirtyValues = false;
    return OK;
}

Status getFloat64(ModelInstance* comp, ValueReference vr, double values[], size_t nValues, size_t* index) {
    if (vr == vr_time) {
        ASSERT_NVALUES(1);
        values[(*index)++] = comp->time;
        return OK;
    }
    if (vr >= N_VARIABLES) {
        logError(comp, "Get Float64 is not allowed for value reference %u.", vr);
        return Error;
    }
    Status status = calculateValues(comp);
    if (status > Warning) return status;
    ASSERT_NVALUES(1);
    values[(*index)++] = comp->modelData.values[vr];
    return OK;
}

Status setFloat64(ModelInstance* comp, ValueReference vr, const double values[], size_t nValues, size_t* index) {
    if (vr == vr_time || vr == vr_Mx || vr == vr_My || vr == vr_Mz || vr >= N_VARIABLES) {
        logError(comp, "Set Float64 is not allowed for value reference %u.", vr);
        return Error;
    }
    ASSERT_NVALUES(1);
    comp->modelData.values[vr] = values[(*index)++];
    comp->isDirtyValues = true;
    return OK;
}

Status eventUpdate(ModelInstance *comp) {
    comp->valuesOfContinuousStatesChanged   = false;
    comp->nominalsOfContinuousStatesChanged = false;
    comp->terminateSimulation               = false;
    comp->nextEventTimeDefined              = false;
    return OK;
}
