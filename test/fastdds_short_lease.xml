<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participants that announce a short lease: a SIGKILLed reader is dropped by
     its writers after 2 s instead of the default 20 s (test_robustness's recorder trials:
     a reader matched while a killed one is still known can get no data for that long). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="vbi_ros_test_short_lease" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>2</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
