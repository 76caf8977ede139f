"""Python user API of the EOM 6DOF Simple Variable Mass ECEF Quaternion block."""
