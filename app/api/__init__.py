"""HTTP layer of the service: dependencies, middleware, one router per resource."""
