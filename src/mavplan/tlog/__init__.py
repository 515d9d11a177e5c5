"""tlog reader (fast selective scan and full pymavlink decode), writer and replay."""
