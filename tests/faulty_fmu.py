"""A test FMU that fails on purpose, written in C as FMUs of other tools are, and compiled by the tests.

pythonfmu cannot return fmi2Error, nor a Discard from initialisation (a Python exception always
becomes fmi2Fatal), so the statuses a master must handle come from this small FMI 2.0 co-simulation
FMU. Its parameters say where it fails and how:

    fault       0 never, 1 fmi2DoStep, 2 fmi2EnterInitializationMode, 3 fmi2ExitInitializationMode,
                4 output y becomes NaN, 5 output y becomes +Inf, 6 fmi2GetReal (from t >= fault_time);
                faults that end the process in fmi2DoStep (from t >= fault_time), as FMUs of other tools do:
                7 a segmentation fault (a write through a null pointer), 8 abort(), 9 exit(3),
                10 a hang (an endless loop; it sleeps, so as not to burn the test machine's cores)
    status      the status returned: 2 Discard, 3 Error, 4 Fatal
    fault_time  from this time on [s] (doStep from t >= fault_time; y at t >= fault_time)

Its output y is the time [s]. With logging on it says what it does at OK status (a debug line per call, as many
tools' FMUs do), which a failure's message must not repeat as its cause. It is strict the way real FMUs are: a call it may not receive after
an Error (anything but fmi2FreeInstance/fmi2Reset) or a Fatal (anything at all) aborts the process.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

C_SOURCE = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef int fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* allocateMemory;
    void* freeMemory;
    void* stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    char name[256];
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int fault, status;
    double fault_time, time, y;
    int failed; /* worst status returned so far */
    int logging; /* loggingOn: the OK-level debug lines */
} Instance;

static void debug(Instance* m, const char* what, double t) {
    char text[512];
    if (!m->logging || !m->logger) return;
    snprintf(text, sizeof text, "%s from t = %g s", what, t);
    m->logger(m->env, m->name, fmi2OK, "logEvents", text);
}

static void say(Instance* m, fmi2Status status, const char* what) {
    char text[512];
    snprintf(text, sizeof text, "injected fault in %s at t = %g s", what, m->time);
    if (m->logger) m->logger(m->env, m->name, status, "logStatusError", text);
}

/* a strict FMU: after Error only FreeInstance/Reset, after Fatal nothing */
static void allowed(Instance* m, const char* function, int after_error_ok) {
    if (m->failed >= fmi2Fatal || (m->failed >= fmi2Error && !after_error_ok)) {
        fprintf(stderr, "Faulty: %s called after the FMU returned %s\n", function,
                m->failed >= fmi2Fatal ? "fmi2Fatal" : "fmi2Error");
        abort();
    }
}

static fmi2Status fail(Instance* m, const char* what) {
    say(m, (fmi2Status)m->status, what);
    if (m->status > m->failed) m->failed = m->status;
    return (fmi2Status)m->status;
}

static void update(Instance* m) {
    m->y = m->time;
    if (m->time >= m->fault_time - 1e-12) {
        if (m->fault == 4) m->y = NAN;
        if (m->fault == 5) m->y = INFINITY;
    }
}

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance* m = (Instance*)calloc(1, sizeof(Instance));
    if (!m) return NULL;
    strncpy(m->name, name ? name : "Faulty", sizeof m->name - 1);
    m->logger = cb ? cb->logger : NULL;
    m->env = cb ? cb->componentEnvironment : NULL;
    m->status = fmi2Error;
    m->fault_time = 0.05;
    m->logging = logging;
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2FreeInstance", 1);
    free(m);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDefined, fmi2Real stop) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2SetupExperiment", 0);
    m->time = start;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2EnterInitializationMode", 0);
    if (m->fault == 2) return fail(m, "fmi2EnterInitializationMode");
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2ExitInitializationMode", 0);
    if (m->fault == 3) return fail(m, "fmi2ExitInitializationMode");
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) { allowed((Instance*)c, "fmi2Terminate", 0); return fmi2OK; }

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2Reset", 1);
    m->failed = 0;
    m->time = 0.0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2GetReal", 0);
    update(m);
    if (m->fault == 6 && m->time >= m->fault_time - 1e-12) return fail(m, "fmi2GetReal");
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) value[i] = m->fault_time;
        else if (vr[i] == 3) value[i] = m->y;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2GetInteger", 0);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) value[i] = m->fault;
        else if (vr[i] == 1) value[i] = m->status;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) { return n ? fmi2Error : fmi2OK; }

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2SetReal", 0);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) m->fault_time = value[i];
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2SetInteger", 0);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) m->fault = value[i];
        else if (vr[i] == 1) m->status = value[i];
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) { return n ? fmi2Error : fmi2OK; }

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance* m = (Instance*)c;
    allowed(m, "fmi2DoStep", 0);
    if (m->fault == 1 && t >= m->fault_time - 1e-12) return fail(m, "fmi2DoStep");
    if (m->fault >= 7 && m->fault <= 10 && t >= m->fault_time - 1e-12) {
        say(m, fmi2Warning, "fmi2DoStep"); /* a last message, delivered before the end */
        if (m->fault == 7) *(volatile int*)0 = 1;
        if (m->fault == 8) abort();
        if (m->fault == 9) exit(3);
        for (;;) sleep(1);
    }
    debug(m, "fmi2DoStep", t);
    m->time = t + h;
    return fmi2OK;
}

/* not supported: FMU state, derivatives, asynchronous steps */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) { return fmi2Error; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) { return fmi2Error; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
    const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], const fmi2Real value[]) { return fmi2Error; }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], fmi2Real value[]) { return fmi2Error; }
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* v) { return fmi2Error; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* v) { return fmi2Error; }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* v) { return fmi2Error; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v) { return fmi2Error; }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* v) { return fmi2Error; }
"""

MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Faulty" guid="{6f1d2c3b-0a4e-4d5f-9b8a-7c6d5e4f3a21}"
    description="fails on purpose (quadcosim tests)" generationTool="tests/faulty_fmu.py"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Faulty" canHandleVariableCommunicationStepSize="true"
      canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents"/>
    <Category name="logStatusError"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="fault" valueReference="0" causality="parameter" variability="fixed" initial="exact"
        description="0 never, 1 doStep, 2 enterInitializationMode, 3 exitInitializationMode, 4 y NaN, 5 y Inf, 6 getReal, 7 segfault, 8 abort, 9 exit(3), 10 hang (in doStep)">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="status" valueReference="1" causality="parameter" variability="fixed" initial="exact"
        description="status returned: 2 Discard, 3 Error, 4 Fatal">
      <Integer start="3"/>
    </ScalarVariable>
    <ScalarVariable name="fault_time" valueReference="2" causality="parameter" variability="fixed"
        initial="exact" description="the fault happens from this time on">
      <Real unit="s" start="0.05"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous" initial="calculated"
        description="the time">
      <Real unit="s"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_faulty_fmu(out_dir: Path) -> Path:
    """Compile the C source with the system's C compiler and zip it as out_dir/Faulty.fmu."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler (cc or gcc) is needed to build the faulty test FMU"
    source = out_dir / "faulty.c"
    source.write_text(C_SOURCE)
    library = out_dir / "Faulty.so"
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-fvisibility=hidden", "-o", str(library), str(source), "-lm"],
                   check=True, capture_output=True, text=True)
    fmu = out_dir / "Faulty.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", MODEL_DESCRIPTION)
        zf.write(library, "binaries/linux64/Faulty.so")
        zf.writestr("sources/faulty.c", C_SOURCE)
    return fmu
