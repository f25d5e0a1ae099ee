<?xml version="1.0"?>
<!-- outside the arm workspace: found only when its parent directory is a package path -->
<package format="3">
  <name>demo_gripper</name>
  <version>0.1.0</version>
  <description>A rigid two-finger gripper body for the demo arm.</description>
  <maintainer email="rledctl@example.org">rledctl</maintainer>
  <license>BSD-3-Clause</license>
</package>
