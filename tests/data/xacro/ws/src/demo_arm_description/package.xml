<?xml version="1.0"?>
<package format="3">
  <name>demo_arm_description</name>
  <version>0.1.0</version>
  <description>A 4-dof arm of aluminium tubes, written for rledctl's xacro tests.</description>
  <maintainer email="rledctl@example.org">rledctl</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>demo_arm_common</exec_depend>
</package>
