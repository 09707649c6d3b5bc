"""SSP 1.0 files as data: the object model, the reader (with XSD checks), the writer and packer, the one
literal rule, and the safety checks for untrusted XML and archives. Nothing here runs an FMU."""
