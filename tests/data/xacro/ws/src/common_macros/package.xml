<?xml version="1.0"?>
<!-- the directory is common_macros, the package demo_arm_common: found by its <name> -->
<package format="3">
  <name>demo_arm_common</name>
  <version>0.1.0</version>
  <description>Link and joint macros of the demo arm.</description>
  <maintainer email="rledctl@example.org">rledctl</maintainer>
  <license>BSD-3-Clause</license>
</package>
