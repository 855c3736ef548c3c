"""The dm_control task suite of sharp-mj."""
