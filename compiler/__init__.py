"""The mdlsim compiler: passes from the flat model to generated simulation code."""
