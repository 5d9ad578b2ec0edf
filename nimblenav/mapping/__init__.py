"""Binary masks -> map_server maps in metres: map files (read/write) and scaling."""
