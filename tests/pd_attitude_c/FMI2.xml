<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PdAttitude"
  description="A PD attitude controller in C on the Reference FMUs' framework, sampled every Ts"
  generationTool="hand-written on the Reference FMUs framework" guid="{6C1F3E0A-2B7D-4C55-9E1A-7D0B9C2F4E11}"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="PdAttitude" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="1/s2"><BaseUnit s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="rad"><BaseUnit/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Log events"/>
    <Category name="logStatusError" description="Log error messages"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="1e-3"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time"><Real/></ScalarVariable>
    <ScalarVariable name="roll" valueReference="1" causality="input" variability="continuous" description="roll angle, measured"><Real start="0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="pitch" valueReference="2" causality="input" variability="continuous" description="pitch angle, measured"><Real start="0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="yaw" valueReference="3" causality="input" variability="continuous" description="yaw angle, measured"><Real start="0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="roll_rate" valueReference="4" causality="input" variability="continuous" description="roll rate, measured"><Real start="0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="pitch_rate" valueReference="5" causality="input" variability="continuous" description="pitch rate, measured"><Real start="0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="yaw_rate" valueReference="6" causality="input" variability="continuous" description="yaw rate, measured"><Real start="0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="roll_cmd" valueReference="7" causality="input" variability="continuous" description="roll command"><Real start="0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="pitch_cmd" valueReference="8" causality="input" variability="continuous" description="pitch command"><Real start="0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="yaw_cmd" valueReference="9" causality="input" variability="continuous" description="yaw command"><Real start="0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="yaw_rate_cmd" valueReference="10" causality="input" variability="continuous" description="yaw rate command"><Real start="0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="yaw_acc_cmd" valueReference="11" causality="input" variability="continuous" description="yaw acceleration command"><Real start="0" unit="rad/s2"/></ScalarVariable>
    <ScalarVariable name="Mx" valueReference="12" causality="output" variability="discrete" initial="calculated" description="roll torque, held over each sample period"><Real unit="N.m"/></ScalarVariable>
    <ScalarVariable name="My" valueReference="13" causality="output" variability="discrete" initial="calculated" description="pitch torque, held over each sample period"><Real unit="N.m"/></ScalarVariable>
    <ScalarVariable name="Mz" valueReference="14" causality="output" variability="discrete" initial="calculated" description="yaw torque, held over each sample period"><Real unit="N.m"/></ScalarVariable>
    <ScalarVariable name="kp_roll" valueReference="15" causality="parameter" variability="fixed" initial="exact"><Real start="36.0" unit="1/s2"/></ScalarVariable>
    <ScalarVariable name="kd_roll" valueReference="16" causality="parameter" variability="fixed" initial="exact"><Real start="12.0" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="kp_pitch" valueReference="17" causality="parameter" variability="fixed" initial="exact"><Real start="36.0" unit="1/s2"/></ScalarVariable>
    <ScalarVariable name="kd_pitch" valueReference="18" causality="parameter" variability="fixed" initial="exact"><Real start="12.0" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="kp_yaw" valueReference="19" causality="parameter" variability="fixed" initial="exact"><Real start="36.0" unit="1/s2"/></ScalarVariable>
    <ScalarVariable name="kd_yaw" valueReference="20" causality="parameter" variability="fixed" initial="exact"><Real start="12.0" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="Jxx" valueReference="21" causality="parameter" variability="fixed" initial="exact"><Real start="0.0075" unit="kg.m2"/></ScalarVariable>
    <ScalarVariable name="Jyy" valueReference="22" causality="parameter" variability="fixed" initial="exact"><Real start="0.0075" unit="kg.m2"/></ScalarVariable>
    <ScalarVariable name="Jzz" valueReference="23" causality="parameter" variability="fixed" initial="exact"><Real start="0.013" unit="kg.m2"/></ScalarVariable>
    <ScalarVariable name="Ts" valueReference="24" causality="parameter" variability="fixed" initial="exact"><Real start="0.001" unit="s"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
