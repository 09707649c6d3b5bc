"""A test FMU with outputs and inputs of every FMI 2.0 type, written in C and compiled by the tests.

Its outputs change on a known schedule, so that a run can be checked against the analytic answer: with
k = floor(t / period) (period a parameter, 10 ms by default),

    count   Integer       k
    odd     Boolean       k is odd
    mode    Enumeration   k mod 2 + 1 (the Reference FMUs' Option: items Option 1, Option 2)
    label   String        "count k" (from k >= invalid_from: "count \\xff k", bytes that are not UTF-8)

and it echoes its inputs at once (direct feedthrough): `text` (String) to `echo`, `n` (Integer) to `echo_count`,
`flag` (Boolean) to `echo_flag`. `fault` makes a typed call fail from `fault_time` on with `status`: 1 GetInteger,
2 GetBoolean, 3 GetString, 4 SetString, 5 SetInteger. It saves and restores its state (FMU state functions).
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

enum { PERIOD, FAULT_TIME, FAULT, STATUS, INVALID_FROM, COUNT, ODD, MODE, LABEL, TEXT, N, FLAG, ECHO, ECHO_COUNT,
       ECHO_FLAG };

typedef struct {  /* what an FMU state holds */
    double period, fault_time, time;
    int fault, status, invalid_from, n, flag;
    char text[256];
} Model;

typedef struct {
    char name[256];
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    Model m;
    char label[64];
} Instance;

static int count(const Instance* s) { return (int)floor(s->m.time / s->m.period + 1e-9); }

static int faulty(Instance* s, int which, const char* what) {
    if (s->m.fault != which || s->m.time < s->m.fault_time - 1e-12) return 0;
    char text[256];
    snprintf(text, sizeof text, "injected fault in %s at t = %g s", what, s->m.time);
    if (s->logger) s->logger(s->env, s->name, (fmi2Status)s->m.status, "logStatusError", text);
    return 1;
}

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance* s = (Instance*)calloc(1, sizeof(Instance));
    if (!s) return NULL;
    strncpy(s->name, name ? name : "Typed", sizeof s->name - 1);
    s->logger = cb ? cb->logger : NULL;
    s->env = cb ? cb->componentEnvironment : NULL;
    s->m.period = 0.01, s->m.fault_time = 0.05, s->m.status = fmi2Error, s->m.invalid_from = -1;
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDefined, fmi2Real stop) {
    ((Instance*)c)->m.time = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Instance* s = (Instance*)c;
    memset(&s->m, 0, sizeof s->m);
    s->m.period = 0.01, s->m.fault_time = 0.05, s->m.status = fmi2Error, s->m.invalid_from = -1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance* s = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == PERIOD) value[i] = s->m.period;
        else if (vr[i] == FAULT_TIME) value[i] = s->m.fault_time;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance* s = (Instance*)c;
    if (faulty(s, 1, "fmi2GetInteger")) return (fmi2Status)s->m.status;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case FAULT: value[i] = s->m.fault; break;
        case STATUS: value[i] = s->m.status; break;
        case INVALID_FROM: value[i] = s->m.invalid_from; break;
        case COUNT: value[i] = count(s); break;
        case MODE: value[i] = count(s) % 2 + 1; break;
        case ECHO_COUNT: value[i] = s->m.n; break;
        default: return fmi2Error;
        }
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    Instance* s = (Instance*)c;
    if (faulty(s, 2, "fmi2GetBoolean")) return (fmi2Status)s->m.status;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == ODD) value[i] = count(s) % 2 == 1;
        else if (vr[i] == ECHO_FLAG) value[i] = s->m.flag;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    Instance* s = (Instance*)c;
    if (faulty(s, 3, "fmi2GetString")) return (fmi2Status)s->m.status;
    int k = count(s);
    if (s->m.invalid_from >= 0 && k >= s->m.invalid_from) snprintf(s->label, sizeof s->label, "count \xff %d", k);
    else snprintf(s->label, sizeof s->label, "count %d", k);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == LABEL) value[i] = s->label;
        else if (vr[i] == ECHO) value[i] = s->m.text;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance* s = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == PERIOD) s->m.period = value[i];
        else if (vr[i] == FAULT_TIME) s->m.fault_time = value[i];
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Instance* s = (Instance*)c;
    if (faulty(s, 5, "fmi2SetInteger")) return (fmi2Status)s->m.status;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == FAULT) s->m.fault = value[i];
        else if (vr[i] == STATUS) s->m.status = value[i];
        else if (vr[i] == INVALID_FROM) s->m.invalid_from = value[i];
        else if (vr[i] == N) s->m.n = value[i];
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    Instance* s = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == FLAG) s->m.flag = value[i] != 0;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    Instance* s = (Instance*)c;
    if (faulty(s, 4, "fmi2SetString")) return (fmi2Status)s->m.status;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != TEXT || value[i] == NULL) return fmi2Error;
        strncpy(s->m.text, value[i], sizeof s->m.text - 1);
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    ((Instance*)c)->m.time = t + h;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
    Model* copy = (Model*)malloc(sizeof(Model));
    if (!copy) return fmi2Error;
    *copy = ((Instance*)c)->m;
    *state = copy;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ((Instance*)c)->m = *(Model*)state;
    return fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    free(*state);
    *state = NULL;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* n) {
    *n = sizeof(Model);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte b[], size_t n) {
    if (n != sizeof(Model)) return fmi2Error;
    memcpy(b, state, n);
    return fmi2OK;
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* state) {
    if (n != sizeof(Model)) return fmi2Error;
    Model* copy = (Model*)malloc(sizeof(Model));
    if (!copy) return fmi2Error;
    memcpy(copy, b, n);
    *state = copy;
    return fmi2OK;
}

/* not supported: derivatives, asynchronous steps, status queries */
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
<fmiModelDescription fmiVersion="2.0" modelName="Typed" guid="{3c1f6a2e-8d4b-4e7a-9f10-2b5c7d8e9a01}"
    description="outputs and inputs of every type (quadcosim tests)" generationTool="tests/typed_fmu.py"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Typed" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Option">
      <Enumeration>
        <Item name="Option 1" value="1"/>
        <Item name="Option 2" value="2"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="period" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="fault_time" valueReference="1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.05"/>
    </ScalarVariable>
    <ScalarVariable name="fault" valueReference="2" causality="parameter" variability="fixed" initial="exact"
        description="0 never, 1 GetInteger, 2 GetBoolean, 3 GetString, 4 SetString, 5 SetInteger">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="status" valueReference="3" causality="parameter" variability="fixed" initial="exact">
      <Integer start="3"/>
    </ScalarVariable>
    <ScalarVariable name="invalid_from" valueReference="4" causality="parameter" variability="fixed" initial="exact">
      <Integer start="-1"/>
    </ScalarVariable>
    <ScalarVariable name="count" valueReference="5" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="odd" valueReference="6" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="7" causality="output" variability="discrete" initial="calculated">
      <Enumeration declaredType="Option"/>
    </ScalarVariable>
    <ScalarVariable name="label" valueReference="8" causality="output" variability="discrete" initial="calculated">
      <String/>
    </ScalarVariable>
    <ScalarVariable name="text" valueReference="9" causality="input" variability="discrete">
      <String start=""/>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="10" causality="input" variability="discrete">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="flag" valueReference="11" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="echo" valueReference="12" causality="output" variability="discrete" initial="calculated">
      <String/>
    </ScalarVariable>
    <ScalarVariable name="echo_count" valueReference="13" causality="output" variability="discrete"
        initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="echo_flag" valueReference="14" causality="output" variability="discrete"
        initial="calculated">
      <Boolean/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="13" dependencies="10"/>
      <Unknown index="14" dependencies="11"/>
      <Unknown index="15" dependencies="12"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="13" dependencies="10"/>
      <Unknown index="14" dependencies="11"/>
      <Unknown index="15" dependencies="12"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_typed_fmu(out_dir: Path) -> Path:
    """Compile the C source with the system's C compiler and zip it as out_dir/Typed.fmu."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler (cc or gcc) is needed to build the typed test FMU"
    source = out_dir / "typed.c"
    source.write_text(C_SOURCE)
    library = out_dir / "Typed.so"
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-fvisibility=hidden", "-o", str(library), str(source), "-lm"],
                   check=True, capture_output=True, text=True)
    fmu = out_dir / "Typed.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", MODEL_DESCRIPTION)
        zf.write(library, "binaries/linux64/Typed.so")
        zf.writestr("sources/typed.c", C_SOURCE)
    return fmu
