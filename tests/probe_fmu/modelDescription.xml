<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="probe" guid="{6b1f3a52-probe-0001}"
  description="Test FMU of the engine: one input and output per type, failures on demand"
  generationTool="vsphs tests" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="probe" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="1"/></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="x_in" valueReference="1" causality="input" variability="continuous"><Real start="0" unit="1"/></ScalarVariable>
    <ScalarVariable name="i_in" valueReference="2" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="b_in" valueReference="3" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="10" causality="output" variability="continuous" initial="calculated"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="i" valueReference="11" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="b" valueReference="12" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="fail_time" valueReference="20" causality="parameter" variability="tunable" initial="exact"><Real start="-1" unit="1"/></ScalarVariable>
    <ScalarVariable name="fail_status" valueReference="21" causality="parameter" variability="tunable" initial="exact"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="nan_time" valueReference="22" causality="parameter" variability="tunable" initial="exact"><Real start="-1" unit="1"/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="23" causality="parameter" variability="tunable" initial="exact"><Real start="0.5" unit="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
