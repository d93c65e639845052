<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the cdmp rclpy clients (launch_scripts/cdmp_client.py, tests, benchmarks):
     4 MB UDP socket buffers, so that a 1 kHz trajectory (~400 KB in ~6 UDP fragments of 64 KB)
     is not dropped by the kernel's default 208 KB receive buffer (seen as RcvbufErrors in
     /proc/net/snmp and ~2 s repair latencies). Needs net.core.rmem_max >= 4 MB (it is here). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="cdmp_default" is_default_profile="true">
    <rtps>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
    </rtps>
  </participant>
</profiles>
