"""Settings, security and the ports (protocols) the service's adapters implement."""
