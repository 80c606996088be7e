"""One router per resource; ``app.main.ROUTERS`` lists them."""
