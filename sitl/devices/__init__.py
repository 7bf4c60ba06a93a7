"""Register-level fakes of the ADIS16407, LS20031 and MB1242, strict like the wire."""
