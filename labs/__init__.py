"""Lab sheets and grading; uses sim, never app.

No lab module is built yet: the lab-sheet schema, the built-in labs and the
grading engine arrive with their own issue.
"""
