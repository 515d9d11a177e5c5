"""Mission model, readers (native YAML, QGC .plan, QGC WPL 110) and geodesy."""
