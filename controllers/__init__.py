"""Flight software: APF planners and the cascaded controller. NumPy/SciPy only, never MuJoCo."""
