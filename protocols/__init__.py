"""The study protocol: conditions, cadences, phase schedules, chimes and the runner."""
