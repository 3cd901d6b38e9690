"""Inner-loop step responses of each vehicle class, measured as the report's figures
(``make demo`` prints them beside the report's values; the inner-loop tests check them)."""
