<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mi_lab</name>
  <version>0.1.0</version>
  <description>The offline lab of the Maneuver Interruption planner: in-process closed loop, FDM tracker, experiments, Monte Carlo, pruning, library and connection builders.</description>
  <maintainer email="maintainers@maneuver-interruption.org">Maneuver Interruption maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mi_common</exec_depend>
  <exec_depend>mi_fdm</exec_depend>
  <exec_depend>mi_controller</exec_depend>
  <exec_depend>mi_sensor</exec_depend>
  <exec_depend>mi_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
